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
from ..plotting.workers import submit
from ..sim.result import atomic_write, versions
from .spec import ScenarioOutcome

__all__ = [
    "write_outputs",
    "write_dataset",
    "netcdf_encoding",
    "check_output_dir",
    "locked_output_dir",
    "to_jsonable",
]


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
    end (``metrics.json`` last); within
    :func:`~l1coord.plotting.workers.render_workers`, ``result.nc`` is written by
    the worker process while this one renders figures; the previous run's ``result.nc``,
    ``metrics.json``, figures and declared outputs in ``out_dir`` are replaced,
    other files are kept.  Returns the final path of every file written.
    """
    out = pathlib.Path(out_dir)
    rel: list[str] = []
    ds = outcome.dataset
    owned = {"result.nc", "metrics.json", "figures"}
    owned |= {pathlib.PurePath(name).parts[0] for name in outcome.spec.outputs if name}

    def write(stage: pathlib.Path) -> None:
        dataset = submit(write_dataset, ds, stage / "result.nc")  # in a worker, if there is one
        try:
            if figures and ds is not None and ds.sizes.get("time", 2) > 1:  # studies: no time
                for p in outcome.spec.plotter(outcome, stage / "figures"):
                    rel.append(str(pathlib.Path(p).relative_to(stage)))
        except BaseException:
            dataset.wait()  # nothing left writing into the staging directory
            raise
        dataset.result()
        rel.insert(0, "result.nc")
        _write_metrics(stage / "metrics.json", outcome, extra_metrics)
        rel.append("metrics.json")

    staged_write(out, write, owned=owned)
    return {name: out / name for name in rel}


#: Variables of at least this many bytes are stored compressed and chunked in ``result.nc``.
COMPRESS_BYTES = 64 * 2**20
#: Target size of one chunk of a compressed variable [bytes, uncompressed].
CHUNK_BYTES = 4 * 2**20


def netcdf_encoding(ds) -> dict:
    """The netCDF encoding of the large variables of ``ds``: zlib (level 1, byte shuffle).

    A variable of at least ``COMPRESS_BYTES`` is compressed in chunks of
    about ``CHUNK_BYTES``: whole rows of its trailing dimensions, as many
    consecutive entries of its leading dimensions as fit (one entry of the first
    dimension when a single one is larger), so reading a time window of one
    tracker decompresses only the chunks it needs.  Smaller variables are stored
    contiguous and uncompressed (compressing them costs more time than the
    space is worth).  Compression is lossless: the values read back are the
    values written.
    """
    out = {}
    for name, var in ds.variables.items():
        if var.nbytes < COMPRESS_BYTES or var.ndim == 0 or var.dtype.kind not in "fiub":
            continue
        shape = var.shape
        chunks = list(shape)
        size = var.dtype.itemsize * int(np.prod(shape))
        for axis in range(len(shape)):
            if size <= CHUNK_BYTES:
                break
            rest = size // shape[axis]  # bytes of one entry along this axis
            chunks[axis] = max(1, min(shape[axis], CHUNK_BYTES // max(1, rest)))
            size = rest * chunks[axis]
            if chunks[axis] > 1:
                break
        out[name] = {"zlib": True, "complevel": 1, "shuffle": True, "chunksizes": tuple(chunks)}
    return out


def write_dataset(ds, path: str | os.PathLike) -> pathlib.Path:
    """Write ``ds`` as netCDF-4 at ``path`` atomically, large variables compressed
    (:func:`netcdf_encoding`)."""
    encoding = netcdf_encoding(ds)
    return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding))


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
