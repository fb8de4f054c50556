"""Writing a scenario's outputs: ``result.nc``, figures, then ``metrics.json``.

Every file is written atomically (a temporary file renamed into place), and
``metrics.json`` is written last, so a directory whose ``metrics.json`` exists
holds a complete run; its ``status`` says whether the run succeeded.
"""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from ..errors import OutputError
from ..sim.result import atomic_write, versions
from .spec import ScenarioOutcome

__all__ = ["write_outputs", "check_output_dir", "to_jsonable"]


def to_jsonable(obj):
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


def check_output_dir(out_dir) -> pathlib.Path:
    """Create ``out_dir`` if needed and refuse one that cannot be written."""
    out = pathlib.Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output directory {str(out)!r}: "
                          f"{exc.strerror or exc}") from None
    if not os.access(out, os.W_OK):
        raise OutputError(f"the output directory {str(out)!r} is not writable")
    return out


def write_outputs(outcome: ScenarioOutcome, out_dir, *, figures: bool = True,
                  extra_metrics: dict | None = None) -> dict[str, pathlib.Path]:
    """Write ``result.nc``, the figures and ``metrics.json`` under ``out_dir``."""
    out = check_output_dir(out_dir)
    paths = {}
    ds = outcome.dataset
    paths["result.nc"] = atomic_write(out / "result.nc",
                                      lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))
    if figures and ds is not None and ds.sizes.get("time", 2) > 1:  # studies have no time
        for p in outcome.spec.plotter(outcome, out / "figures"):
            paths[str(pathlib.Path(p).relative_to(out))] = pathlib.Path(p)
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

    paths["metrics.json"] = atomic_write(out / "metrics.json", _write)
    return paths
