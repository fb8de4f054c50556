"""Built-in studies of a sweep: Theorem 2.3.3 on ``ch2-mimo``; imperfect networks.

Theorem 2.3.3 bounds the error between the closed loop and the desired
system (2.2.5), and the bound shrinks as ``T_s -> 0`` and ``k -> infinity``.
For a ``ch2-mimo`` sweep whose grid contains ``T_s``, the study takes the
metric ``max_abs_y_minus_y_des_after_transient`` of each run, its worst
channel, and the mean over the seeds (successful runs only), and for each
combination of the other grid axes (e.g. each ``k``) fits the slope of
``log(error)`` against ``log(T_s)`` by least squares.  It writes
``theorem_2_3_3.csv`` and the log-log figure ``figures/theorem_2_3_3.png``.

With ``h`` left at its default (``None``), each run integrates with
``h = T_s``, so a coarser ``T_s`` also coarsens the integration; hold the
step fixed with ``--set h=1e-5`` (``T_s`` must be a multiple of ``h``).

For a sweep of a framework scenario whose grid contains ``tau`` or ``p_loss``
(:mod:`l1coord.framework.network`), the network study takes each tracker's final
coordination error against the perfect network's run,
``coordination_error_vs_perfect_network.<tracker>.final``, its mean over the
successful seeds, and draws it against the first of ``tau`` and ``p_loss`` on the
grid, one line per tracker and combination of the other axes (e.g. ``p_loss``,
``exchange``): ``network_study.csv`` and ``figures/network_study.png``.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
import pathlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..sim.result import atomic_write
from .spec import SweepSpec

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "TheoremCurve",
    "theorem_233_curves",
    "theorem_233_table",
    "write_studies",
    "ERROR_METRIC",
    "STUDY_FILES",
    "NetworkCurve",
    "network_curves",
]

#: Every file a study may write under the sweep's directory.
STUDY_FILES = (
    "theorem_2_3_3.csv",
    "theorem_2_3_3.txt",
    "figures/theorem_2_3_3.png",
    "network_study.csv",
    "figures/network_study.png",
)
NETWORK_METRIC = "coordination_error_vs_perfect_network.{}.final"
NETWORK_AXES = ("tau", "p_loss")

ERROR_METRIC = "max_abs_y_minus_y_des_after_transient"


@dataclass(frozen=True)
class TheoremCurve:
    """Mean worst-channel tracking error against ``T_s`` for fixed other parameters.

    Attributes
    ----------
    label : str
        The other grid axes' values, e.g. ``"k=80"`` (empty without other axes).
    fixed : dict
        Those values.
    T_s : (n,) ndarray
    error : (n,) ndarray
        Mean over successful seeds of ``max_channel max_abs_y_minus_y_des_after_transient``
        (NaN where no run succeeded).
    std : (n,) ndarray
        Standard deviation over the same seeds (0 for a single seed).
    n_success : (n,) ndarray of int
    slope : float
        Least-squares slope of ``log error`` against ``log T_s`` (NaN with
        fewer than two finite points).
    """

    label: str
    fixed: dict
    T_s: np.ndarray
    error: np.ndarray
    std: np.ndarray
    n_success: np.ndarray
    slope: float


def theorem_233_curves(ds: xr.Dataset) -> list[TheoremCurve]:
    """The curves of the Theorem 2.3.3 study from a ``ch2-mimo`` sweep Dataset over ``T_s``."""
    err = ds[ERROR_METRIC]
    if "channel" in err.dims:
        err = err.max("channel", skipna=False)
    err = err.where(ds["status"] == "success")
    others = [d for d in err.dims if d not in ("T_s", "seed")]
    curves = []
    for combo in itertools.product(*(range(ds.sizes[d]) for d in others)):
        sel = err.isel({d: i for d, i in zip(others, combo)}).transpose("T_s", "seed")
        fixed = {d: ds[d].values[i].item() for d, i in zip(others, combo)}
        vals = sel.values
        n_ok = np.sum(np.isfinite(vals), axis=1)
        with np.errstate(invalid="ignore"):
            mean = np.where(n_ok > 0, np.nansum(vals, axis=1) / np.maximum(n_ok, 1), np.nan)
            sq = np.nansum((vals - mean[:, None]) ** 2, axis=1)
            std = np.where(n_ok > 0, np.sqrt(sq / np.maximum(n_ok, 1)), np.nan)
        T_s = np.asarray(ds["T_s"].values, dtype=float)
        good = np.isfinite(mean) & (mean > 0)
        slope = (
            float(np.polyfit(np.log(T_s[good]), np.log(mean[good]), 1)[0])
            if np.count_nonzero(good) >= 2
            else float("nan")
        )
        label = ", ".join(
            f"{d}={v:g}" if isinstance(v, float) else f"{d}={v}" for d, v in fixed.items()
        )
        curves.append(
            TheoremCurve(
                label=label, fixed=fixed, T_s=T_s, error=mean, std=std, n_success=n_ok, slope=slope
            )
        )
    return curves


def theorem_233_table(curves: list[TheoremCurve]) -> tuple[list[str], list[list]]:
    """Header and rows (one per curve and ``T_s``) of the study's table."""
    names = list(curves[0].fixed) if curves else []
    header = names + ["T_s", "mean_worst_error", "std", "n_success", "slope"]
    rows = []
    for c in curves:
        for j, ts in enumerate(c.T_s):
            rows.append(
                [c.fixed[n] for n in names]
                + [float(ts), float(c.error[j]), float(c.std[j]), int(c.n_success[j]), c.slope]
            )
    return header, rows


def format_table(header: list[str], rows: list[list]) -> str:
    """The table as aligned text."""
    cells = [header] + [[f"{v:.4g}" if isinstance(v, float) else str(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells)


@dataclass(frozen=True)
class NetworkCurve:
    """Mean final coordination error against the perfect network, over one grid axis.

    Attributes
    ----------
    tracker : str
    axis : str
        ``"tau"`` or ``"p_loss"``.
    fixed : dict
        The other grid axes' values.
    x, error : (n,) ndarray
        The axis' values and the mean over successful seeds (NaN where none succeeded).
    """

    tracker: str
    axis: str
    fixed: dict
    x: np.ndarray
    error: np.ndarray

    @property
    def label(self) -> str:
        rest = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in self.fixed.items())  # fmt: skip
        return self.tracker + (f", {rest}" if rest else "")


def network_curves(ds: xr.Dataset) -> list[NetworkCurve]:
    """The curves of the network study from a sweep Dataset over ``tau`` or ``p_loss``."""
    axis = next(a for a in NETWORK_AXES if a in ds.dims)
    curves = []
    for tracker in ("l1", "nominal", "mrac", "ideal"):
        name = NETWORK_METRIC.format(tracker)
        if name not in ds:
            continue
        err = ds[name].where(ds["status"] == "success")
        others = [d for d in err.dims if d not in (axis, "seed")]
        for combo in itertools.product(*(range(ds.sizes[d]) for d in others)):
            sel = err.isel({d: i for d, i in zip(others, combo)}).transpose(axis, "seed")
            vals = sel.values
            n_ok = np.sum(np.isfinite(vals), axis=1)
            mean = np.where(n_ok > 0, np.nansum(vals, axis=1) / np.maximum(n_ok, 1), np.nan)
            fixed = {d: ds[d].values[i].item() for d, i in zip(others, combo)}
            x = np.asarray(ds[axis].values, dtype=float)
            curves.append(NetworkCurve(tracker, axis, fixed, x, mean))
    return curves


def _write_network_study(ds, out: pathlib.Path, figures: bool) -> dict[str, pathlib.Path]:
    curves = network_curves(ds)
    if not curves:
        return {}
    names = sorted({k for c in curves for k in c.fixed})
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["tracker", *names, curves[0].axis, "mean_final_coordination_error"])
    for c in curves:
        for xv, ev in zip(c.x, c.error):
            writer.writerow([c.tracker, *(c.fixed.get(n, "") for n in names), float(xv),
                             float(ev)])  # fmt: skip
    text = buf.getvalue()
    files = {
        "network_study.csv": atomic_write(
            out / "network_study.csv", lambda tmp: pathlib.Path(tmp).write_text(text)
        )
    }
    if figures:
        from ..plotting.sweeps import plot_network_study

        files["figures/network_study.png"] = plot_network_study(
            curves, out / "figures" / "network_study.png"
        )
    return files


def write_studies(
    sweep: SweepSpec, ds: xr.Dataset, out_dir: str | os.PathLike, *, figures: bool = True
) -> dict[str, pathlib.Path]:
    """Write the built-in studies that apply to ``sweep``; return name -> path.

    Theorem 2.3.3 for ``ch2-mimo`` with ``T_s`` on the grid (the table
    ``theorem_2_3_3.csv``, its text in ``theorem_2_3_3.txt``, and the figure); the
    network study for a framework scenario with ``tau`` or ``p_loss`` on the grid.
    """
    out = pathlib.Path(out_dir)
    if any(a in sweep.grid for a in NETWORK_AXES) and any(
        NETWORK_METRIC.format(t) in ds for t in ("l1", "nominal", "mrac")
    ):
        return _write_network_study(ds, out, figures)
    if sweep.scenario != "ch2-mimo" or "T_s" not in sweep.grid or ERROR_METRIC not in ds:
        return {}
    curves = theorem_233_curves(ds)
    header, rows = theorem_233_table(curves)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    text = buf.getvalue()
    files = {
        "theorem_2_3_3.csv": atomic_write(
            out / "theorem_2_3_3.csv", lambda tmp: pathlib.Path(tmp).write_text(text)
        )
    }
    pretty = format_table(header, rows) + "\n"
    files["theorem_2_3_3.txt"] = atomic_write(
        out / "theorem_2_3_3.txt", lambda tmp: pathlib.Path(tmp).write_text(pretty)
    )
    if figures:
        from ..plotting.sweeps import plot_theorem_233

        files["figures/theorem_2_3_3.png"] = plot_theorem_233(
            curves, out / "figures" / "theorem_2_3_3.png"
        )
    return files
