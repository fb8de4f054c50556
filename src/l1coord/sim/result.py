"""The result of one simulation: time, signals, status, and how to save them."""

from __future__ import annotations

import enum
import os
import pathlib
import tempfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import OutputError, UnknownNameError, did_you_mean

__all__ = ["Status", "SimulationResult", "atomic_write", "versions"]


class Status(enum.StrEnum):
    """Outcome of a run, one for every loop of l1coord.

    A string enum: ``Status.SUCCESS == "success"``, and it prints and serialises
    as its value.  Where and when a failed run stopped is in the result's
    ``message`` (and in the :class:`~l1coord.errors.SimulationError` a run with
    ``throw=True`` raises).
    """

    SUCCESS = "success"
    DIVERGED = "diverged"
    COLLISION = "collision"
    FAILED = "failed"


def versions() -> dict[str, str]:
    """Versions of l1coord and of the libraries that shape its results."""
    import numba
    import scipy

    from .. import __version__

    return {
        "l1coord": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
    }


def atomic_write(path: str | os.PathLike, writer) -> pathlib.Path:
    """Call ``writer(tmp_path)`` and move the finished file to ``path``.

    A failed or interrupted write leaves no file at ``path`` (only a removed
    temporary), so a file that exists is always complete.
    """
    path = pathlib.Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
    except OSError as exc:
        raise OutputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    try:
        writer(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Recorded trajectory of a closed loop.

    Attributes
    ----------
    time : (n,) ndarray
        Recorded times [s].
    signals : dict of str to ndarray
        Recorded signals, each with ``time`` as first axis: ``x`` (plant state),
        ``y`` (measured output), ``u`` (control, held over each step), ``r``
        (reference), and the controller's signals (e.g. ``sigma_hat``).
    dims : dict of str to tuple of str
        Dimension names of each signal (after ``time``).
    status : Status
    message : str
        Empty on success; otherwise where and when the run failed.
    attrs : dict
        Metadata: step, adaptation period, stepper, units, spec, seed, versions, timing.
        ``attrs["units"]`` and ``attrs["long_names"]`` (name -> text) and
        ``attrs["coords"]`` (dimension -> labels) shape :meth:`to_xarray`.

    This is the one result type of l1coord's loops: the framework's
    :class:`~l1coord.framework.FrameworkResult` and the ideal network's
    :class:`~l1coord.cooperative.IdealRun` are this class with named accessors.
    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    dims: dict[str, tuple[str, ...]]
    status: Status = Status.SUCCESS
    message: str = ""
    attrs: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise UnknownNameError(
                f"no signal {name!r} in this result; available: "
                f"{sorted(self.signals)}{did_you_mean(name, self.signals)}"
            ) from None

    @property
    def ok(self) -> bool:
        return self.status is Status.SUCCESS

    def to_xarray(self):
        """An :class:`xarray.Dataset` with dimension ``time`` and one variable per signal."""
        import xarray as xr

        units = self.attrs.get("units", {})
        long_names = self.attrs.get("long_names", {})
        data_vars = {}
        for name, arr in self.signals.items():
            dims = ("time",) + tuple(self.dims.get(name, ()))
            data_vars[name] = xr.Variable(
                dims,
                arr,
                attrs={"units": units.get(name, "1"), "long_name": long_names.get(name, name)},
            )
        coords = {"time": ("time", self.time, {"units": "s"})}
        for dim, labels in self.attrs.get("coords", {}).items():
            coords[dim] = (dim, list(labels))
        ds = xr.Dataset(data_vars, coords=coords)
        for key, val in self.attrs.items():
            if key in ("units", "long_names", "coords"):
                continue
            if isinstance(val, (bool, np.bool_)):
                ds.attrs[key] = int(val)  # netCDF has no boolean attributes
            elif isinstance(val, (str, int, float, np.integer, np.floating)):
                ds.attrs[key] = val
            elif isinstance(val, dict):
                import json

                ds.attrs[key] = json.dumps(val, default=str)
        ds.attrs["status"] = self.status.value
        ds.attrs["message"] = self.message
        return ds

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write netCDF atomically (no half-written file is ever left at ``path``)."""
        ds = self.to_xarray()
        return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))
