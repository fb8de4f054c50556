"""The per-run store of a sweep and the assembled xarray Dataset.

Every finished run is one small JSON file ``DIR/points/<key>.json``, written
atomically, named by :func:`l1coord.sweeps.spec.point_key` of (scenario,
parameter values, seed).  A rerun skips every run whose file exists and holds
a valid record.  A file that is not one (not JSON, another run's key, a
status or message that is not text, a metric that is not a number or a list
of numbers) is recomputed and overwritten, with a :class:`PointFileWarning`
naming the file and what is wrong with it.  When
all runs are stored the Dataset is assembled from the files and written
atomically (``DIR/sweep.nc``, or ``DIR/sweep.zarr``), so a result file that
exists holds the complete sweep.

Metrics become variables
------------------------
* a scalar metric becomes a variable with dimensions ``(*grid axes, seed)``;
* a list metric named ``*_range`` (a ``[min, max]`` pair) becomes two
  variables with the suffixes ``_min`` and ``_max``;
* any other list metric (per channel, e.g. ``max_abs_y_minus_y_des_after_transient``)
  becomes a variable with a trailing ``channel`` dimension (``0 .. n-1``; a
  shorter list is padded with NaN);
* a nested mapping (e.g. ``sampled_parameters``) becomes one variable per
  entry, named ``outer.inner``.

Two more variables, ``status`` (``"success"``, ``"diverged"``, ``"failed"``,
...) and ``message`` (empty on success), record how each run ended; a run
without a metric has NaN there.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import tempfile
import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import OutputError, ValidationError, describe
from ..sim.result import atomic_write, versions
from .spec import SweepSpec, point_key

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "flatten_metrics",
    "PointStore",
    "PointFileWarning",
    "check_record",
    "assemble_dataset",
    "save_dataset",
    "require_format",
    "FORMATS",
]

#: Result formats and their file names.
FORMATS = {"netcdf": "sweep.nc", "zarr": "sweep.zarr"}


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)  # "nan", "inf" from JSON-safe encoders
        except ValueError:
            return None
    return None


def flatten_metrics(metrics: Mapping[str, Any]) -> dict[str, float | list[float]]:
    """Flatten a run's metrics into scalars and per-channel lists (see the module docstring).

    Non-numeric entries (text) are left out.
    """
    out: dict[str, float | list[float]] = {}

    def put(name: str, value: Any):
        if isinstance(value, Mapping):
            for k, v in value.items():
                put(f"{name}.{k}", v)
            return
        if isinstance(value, (list, tuple, np.ndarray)):
            nums = [_number(v) for v in np.ravel(np.asarray(value, dtype=object))]
            if not nums or any(v is None for v in nums):
                return
            if name.endswith("_range") and len(nums) == 2:
                out[f"{name}_min"], out[f"{name}_max"] = nums
            else:
                out[name] = nums
            return
        num = _number(value)
        if num is not None:
            out[name] = num

    for key, val in metrics.items():
        put(str(key), val)
    return out


class PointFileWarning(UserWarning):
    """A stored point file of a sweep is not a valid record; the run is recomputed."""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_record(rec: Any, key: str) -> str | None:
    """What is wrong with the stored record ``rec`` of run ``key``, or ``None`` if valid."""
    if not isinstance(rec, dict):
        return f"expected a JSON object, got {type(rec).__name__}"
    if rec.get("key") != key:
        return f"'key' is {str(rec.get('key'))[:80]!r}, not the file's run {key!r}"
    if not isinstance(rec.get("status"), str):
        return f"'status': expected text, got {type(rec.get('status')).__name__}"
    if not isinstance(rec.get("message", ""), str):
        return f"'message': expected text, got {type(rec.get('message')).__name__}"
    metrics = rec.get("metrics", {})
    if not isinstance(metrics, dict):
        return f"'metrics': expected a JSON object, got {type(metrics).__name__}"
    for name, val in metrics.items():
        if isinstance(val, list):
            if not val or not all(_is_number(v) for v in val):
                return f"metric {str(name)[:80]!r}: expected a list of numbers, got {val!r:.80}"
        elif not _is_number(val):
            return f"metric {str(name)[:80]!r}: expected a number, got {val!r:.80}"
    return None


class PointStore:
    """The directory ``DIR/points`` of finished runs, one JSON file per run.

    Parameters
    ----------
    out_dir : path
        The sweep's output directory (created if needed).
    """

    def __init__(self, out_dir: str | os.PathLike):
        self.root = pathlib.Path(out_dir) / "points"
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(
                f"cannot create the output directory {str(self.root)!r}: {exc.strerror or exc}"
            ) from None
        if not os.access(self.root, os.W_OK):
            raise OutputError(f"the output directory {str(self.root)!r} is not writable")

    def path(self, key: str) -> pathlib.Path:
        """File of the run ``key``."""
        return self.root / f"{key}.json"

    def load(self, key: str) -> dict | None:
        """The stored record of run ``key``, or ``None`` when it is not (validly) stored.

        A file that exists but holds no valid record gives a
        :class:`PointFileWarning` naming it, and ``None`` (the run is recomputed).
        """
        path = self.path(key)
        try:
            with open(path, "rb") as fh:
                rec = json.loads(fh.read().decode("utf-8"))
            why = check_record(rec, key)
        except FileNotFoundError:
            return None
        except OSError as exc:
            why = f"cannot read it ({exc.strerror or exc})"
        except (ValueError, RecursionError) as exc:
            why = f"not valid JSON ({str(exc)[:120]})"
        if why is None:
            return rec
        warnings.warn(
            f"sweep point file {str(path)!r}: {why}; the run is recomputed",
            PointFileWarning,
            stacklevel=2,
        )
        return None

    def save(self, record: Mapping[str, Any]) -> pathlib.Path:
        """Write one run's record atomically."""
        text = json.dumps(dict(record), allow_nan=True, sort_keys=True)

        def _write(tmp):
            with open(tmp, "w") as fh:
                fh.write(text + "\n")

        return atomic_write(self.path(record["key"]), _write)


def require_format(fmt: str) -> str:
    """Check the result format and that its library is installed; return the file name."""
    if fmt not in FORMATS:
        raise ValidationError(describe("format", "'netcdf' or 'zarr'", fmt))
    if fmt == "zarr":
        try:
            import zarr  # noqa: F401
        except ImportError:
            raise ValidationError(
                describe(
                    "format",
                    "an installed writer",
                    "zarr",
                    hint="the zarr package is not installed: pip install zarr, "
                    "or use --format netcdf",
                )
            ) from None
    return FORMATS[fmt]


def assemble_dataset(sweep: SweepSpec, records: Mapping[str, Mapping[str, Any]]) -> xr.Dataset:
    """The sweep's Dataset from its stored records.

    Parameters
    ----------
    sweep : SweepSpec
    records : mapping of key to record
        Every run of the sweep (keys from :func:`~l1coord.sweeps.spec.point_key`).

    Returns
    -------
    xarray.Dataset
        Dimensions: one per grid axis (in grid order) then ``seed`` (and
        ``channel`` for per-channel metrics); variables as in the module
        docstring; attributes: the sweep's description.
    """
    import xarray as xr

    axes = sweep.axes()
    points = sweep.points()
    seeds = sweep.seed_list()
    shape = tuple(len(v) for v in axes.values()) + (len(seeds),)
    dims = tuple(axes) + ("seed",)
    scalars: dict[str, np.ndarray] = {}
    vectors: dict[str, dict[tuple, list[float]]] = {}
    status = np.full(shape, "missing", dtype=object)
    message = np.full(shape, "", dtype=object)
    n_channel = 0
    for point in points:
        spec = sweep.scenario_spec(point)
        for j, seed in enumerate(seeds):
            rec = records[point_key(spec.id, spec.values, seed)]
            idx = point.index + (j,)
            status[idx] = str(rec["status"])
            message[idx] = str(rec.get("message", ""))
            for name, val in rec.get("metrics", {}).items():
                if isinstance(val, list):
                    vectors.setdefault(name, {})[idx] = val
                    n_channel = max(n_channel, len(val))
                else:
                    arr = scalars.get(name)
                    if arr is None:
                        arr = scalars[name] = np.full(shape, np.nan)
                    arr[idx] = float(val)
    data_vars: dict[str, Any] = {}
    for name in sorted(scalars):
        data_vars[name] = (dims, scalars[name])
    for name in sorted(vectors):
        arr = np.full(shape + (n_channel,), np.nan)
        for idx, val in vectors[name].items():
            arr[idx][: len(val)] = val
        data_vars[name] = (dims + ("channel",), arr)
    data_vars["status"] = (dims, status.astype(str))
    data_vars["message"] = (dims, message.astype(str))
    coords: dict[str, Any] = {k: (k, np.asarray(v)) for k, v in axes.items()}
    coords["seed"] = (
        "seed",
        sweep.seed_coordinate(),
        {"description": "run seed (-1: nominal plant, seed=None)"},
    )
    if n_channel:
        coords["channel"] = ("channel", np.arange(n_channel))
    attrs = {
        "scenario": sweep.scenario,
        "sweep": json.dumps(sweep.describe()),
        "versions": json.dumps(versions()),
        "n_runs": int(np.prod(shape)),
        "n_failed": int(np.sum(status != "success")),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def save_dataset(ds: xr.Dataset, out_dir: str | os.PathLike, fmt: str = "netcdf") -> pathlib.Path:
    """Write the Dataset atomically as ``DIR/sweep.nc`` (netCDF) or ``DIR/sweep.zarr``.

    The Zarr store (a directory) is written to a temporary directory and
    renamed into place.
    """
    name = require_format(fmt)
    path = pathlib.Path(out_dir) / name
    if fmt == "netcdf":
        return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))
    tmp = pathlib.Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{name}.", suffix=".part"))
    try:
        ds.to_zarr(tmp / "store", mode="w")
        old = None
        if path.exists():
            old = path.with_name(f".{name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
        os.replace(tmp / "store", path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path
