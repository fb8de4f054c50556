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
    ``p_loss``: one panel per value of ``exchange`` (when it is a grid axis), one colour
    per tracker (thin grey: the ideal agents) and one line style and marker per
    combination of the other grid axes, explained in two legends beside the panels.

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.lines import Line2D

    panels = sorted({str(c.fixed.get("exchange", "")) for c in curves}) or [""]
    fig, axes = new_figure(1, len(panels), width=4.2, height=3.4)
    for ax in axes[0, 1:]:  # one error scale across the panels
        ax.sharey(axes[0, 0])
    colours = {"l1": "C0", "nominal": "C1", "mrac": "C2", "ideal": "0.45"}
    trackers = [t for t in colours if any(c.tracker == t for c in curves)]

    def others(c: NetworkCurve) -> tuple:
        # the curve's grid values besides the panel's exchange
        return tuple(sorted((k, v) for k, v in c.fixed.items() if k != "exchange"))

    rest = sorted({others(c) for c in curves}, key=str)
    looks = [("-", "o"), ("--", "s"), (":", "^"), ("-.", "D"), ((0, (1, 3)), "v")]
    style = {combo: looks[n % len(looks)] for n, combo in enumerate(rest)}
    for ax, panel in zip(axes[0], panels):
        for c in curves:
            if str(c.fixed.get("exchange", "")) != panel:
                continue
            ls, mk = style[others(c)]
            good = np.isfinite(c.error)
            ax.plot(c.x[good], c.error[good], linestyle=ls, marker=mk, ms=4,
                    color=colours.get(c.tracker, "k"),
                    lw=0.8 if c.tracker == "ideal" else 1.4)  # fmt: skip
        if curves:
            ax.set_xlabel({"tau": "delay tau [s]", "p_loss": "loss probability p"}[curves[0].axis])
        ax.set_title(f"exchange = {panel}" if panel else "coordination error")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("final max_i ||q_i - q_i^perfect|| [m]")
    fig.suptitle("Coordination error against the perfect network")
    handles = [Line2D([], [], color=colours[t], lw=1.4, label=t) for t in trackers]
    first = fig.legend(handles=handles, title="tracker", loc="outside right upper",
                       fontsize="small")  # fmt: skip
    if len(rest) > 1 or (rest and rest[0]):
        handles = [
            Line2D([], [], color="k", linestyle=ls, marker=mk, ms=4,
                   label=", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                   for k, v in combo) or "-")
            for combo, (ls, mk) in style.items()
        ]  # fmt: skip
        fig.legend(handles=handles, loc="outside right lower", fontsize="small")
    fig.add_artist(first)
    return save_figure(fig, path)
