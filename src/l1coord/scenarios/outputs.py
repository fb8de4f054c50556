"""Writing a scenario's outputs: ``result.nc``, figures, then ``metrics.json``.

A run is written into a fresh staging directory beside the output directory
and moved into place at the end, ``metrics.json`` last (see
``l1coord._outdir.staged_write``): a directory whose ``metrics.json``
exists holds one complete run, and every ``result.nc`` and figure beside it
is that run's; its ``status`` says whether the run succeeded.  While a run
writes, it holds the directory's lock (``.NAME.lock`` beside it), so a second
run into the same directory is refused.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any

import numpy as np

from .._outdir import locked_output_dir, staged_write
from ..errors import OutputError
from ..sim.result import atomic_write, versions
from .spec import ScenarioOutcome

__all__ = ["write_outputs", "check_output_dir", "locked_output_dir", "to_jsonable"]


def to_jsonable(obj: Any) -> Any:
    """Convert NumPy scalars and arrays (recursively) for ``json.dump``."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    return obj


def check_output_dir(out_dir: str | os.PathLike) -> pathlib.Path:
    """Create ``out_dir`` if needed and refuse one that cannot be written."""
    out = pathlib.Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory {str(out)!r}: {exc.strerror or exc}"
        ) from None
    if not os.access(out, os.W_OK):
        raise OutputError(f"the output directory {str(out)!r} is not writable")
    return out


def write_outputs(
    outcome: ScenarioOutcome,
    out_dir: str | os.PathLike,
    *,
    figures: bool = True,
    extra_metrics: dict | None = None,
) -> dict[str, pathlib.Path]:
    """Write ``result.nc``, the figures and ``metrics.json`` under ``out_dir``.

    The files are written into a staging directory and moved into place at the
    end (``metrics.json`` last); the previous run's ``result.nc``,
    ``metrics.json``, figures and declared outputs in ``out_dir`` are replaced,
    other files are kept.  Returns the final path of every file written.
    """
    out = pathlib.Path(out_dir)
    rel: list[str] = []
    ds = outcome.dataset
    owned = {"result.nc", "metrics.json", "figures"}
    owned |= {pathlib.PurePath(name).parts[0] for name in outcome.spec.outputs if name}

    def write(stage: pathlib.Path) -> None:
        atomic_write(stage / "result.nc", lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))
        rel.append("result.nc")
        if figures and ds is not None and ds.sizes.get("time", 2) > 1:  # studies have no time
            for p in outcome.spec.plotter(outcome, stage / "figures"):
                rel.append(str(pathlib.Path(p).relative_to(stage)))
        _write_metrics(stage / "metrics.json", outcome, extra_metrics)
        rel.append("metrics.json")

    staged_write(out, write, owned=owned)
    return {name: out / name for name in rel}


def _write_metrics(path: pathlib.Path, outcome: ScenarioOutcome, extra_metrics) -> None:
    doc = {
        "scenario": outcome.spec.id,
        "status": outcome.status,
        "message": outcome.message,
        "seed": outcome.seed,
        "metrics": outcome.metrics,
        "spec": outcome.spec.describe(),
        "versions": versions(),
        "timing": outcome.timing,
    }
    if extra_metrics:
        doc.update(extra_metrics)
    text = json.dumps(to_jsonable(doc), indent=2)

    def _write(tmp):
        with open(tmp, "w") as fh:
            fh.write(text + "\n")

    atomic_write(path, _write)
