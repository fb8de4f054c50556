"""Figures of sweeps: the Theorem 2.3.3 study (tracking error against ``T_s``) and the
network study (coordination error against delay or loss)."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .common import new_figure, save_figure

if TYPE_CHECKING:
    from ..sweeps.study import NetworkCurve, TheoremCurve

__all__ = ["plot_theorem_233", "plot_network_study"]


def plot_theorem_233(curves: Sequence[TheoremCurve], path: str | os.PathLike) -> pathlib.Path:
    """Log-log plot of the mean worst-channel ``max |y - y_des|`` after the transient.

    Parameters
    ----------
    curves : list of l1coord.sweeps.study.TheoremCurve
        One line per curve (e.g. per ``k``), with its fitted slope in the legend.
    path : path
        PNG file to write (atomically).

    Returns
    -------
    pathlib.Path
    """
    fig, axes = new_figure()
    ax = axes[0, 0]
    for c in curves:
        good = np.isfinite(c.error) & (c.error > 0)
        slope = "n/a" if not np.isfinite(c.slope) else f"{c.slope:.2f}"
        label = f"{c.label + ', ' if c.label else ''}slope {slope}"
        ax.loglog(c.T_s[good], c.error[good], marker="o", label=label)
    ax.set_xlabel("adaptation period $T_s$ [s]")
    ax.set_ylabel("mean over seeds of the worst channel's max |y - y_des|")
    ax.set_title("Theorem 2.3.3: error to the desired system (2.2.5)")
    ax.grid(True, which="both", alpha=0.3)
    if curves:
        ax.legend(fontsize="small")
    return save_figure(fig, path)


def plot_network_study(curves: Sequence[NetworkCurve], path: str | os.PathLike) -> pathlib.Path:
    """Mean final coordination error against the perfect network's run, over ``tau`` or
    ``p_loss``: one line per tracker (solid L1, dashed nominal, dotted MRAC, thin the
    ideal agents) and combination of the other grid axes.

    Returns
    -------
    pathlib.Path
    """
    fig, axes = new_figure()
    ax = axes[0, 0]
    styles = {"l1": "-", "nominal": "--", "mrac": ":", "ideal": "-"}
    for c in curves:
        good = np.isfinite(c.error)
        ax.plot(c.x[good], c.error[good], styles.get(c.tracker, "-"), marker="o",
                lw=0.8 if c.tracker == "ideal" else 1.5, label=c.label)  # fmt: skip
    if curves:
        ax.set_xlabel({"tau": "delay tau [s]", "p_loss": "loss probability p"}[curves[0].axis])
        ax.legend(fontsize="small")
    ax.set_ylabel("final max_i ||q_i - q_i^perfect|| [m]")
    ax.set_title("Coordination error against the perfect network")
    ax.grid(True, alpha=0.3)
    return save_figure(fig, path)
