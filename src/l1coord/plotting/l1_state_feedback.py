"""Figures of the ``l1-state-feedback`` scenario: outputs, controls and the adaptation sweep."""

from __future__ import annotations

import os
import pathlib
from typing import TYPE_CHECKING

import numpy as np

from .common import new_figure, save_figure

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["plot_l1_state_feedback"]


def plot_l1_state_feedback(ds: xr.Dataset, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """Three figures from an ``l1-state-feedback`` dataset.

    * ``fig_outputs.png``: ``y = x_1`` of each tracker against ``y_des`` and ``r``;
    * ``fig_controls.png``: ``u`` of each tracker;
    * ``fig_adaptation_sweep.png``: tracking error ``y - y_des`` and ``u`` of L1 over
      ``sweep_T_s`` and of MRAC over ``sweep_gamma``.
    """
    figures_dir = pathlib.Path(figures_dir)
    t = ds["time"].values
    trackers = [str(v) for v in ds["tracker"].values]
    paths = []

    fig, axes = new_figure(len(trackers), 1, height=2.4)
    for i, name in enumerate(trackers):
        ax = axes[i, 0]
        ax.plot(t, ds["x"].values[i, :, 0], label=f"y ({name})")
        ax.plot(t, ds["y_des"].values[i, :, 0], "--", label="y_des")
        ax.plot(t, ds["r"].values[:, 0], ":", label="r")
        ax.set(ylabel="output", title=f"{name}: output y = x1")
        ax.legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time (s)")
    paths.append(save_figure(fig, figures_dir / "fig_outputs.png"))

    fig, axes = new_figure(len(trackers), 1, height=2.4)
    for i, name in enumerate(trackers):
        ax = axes[i, 0]
        ax.plot(t, ds["u"].values[i, :, 0], lw=0.8)
        ax.set(ylabel="u", title=f"{name}: control")
    axes[-1, 0].set_xlabel("time (s)")
    paths.append(save_figure(fig, figures_dir / "fig_controls.png"))

    fig, axes = new_figure(2, 2, width=5.0, height=3.0)
    for j, (kind, coord, label) in enumerate(
        (("l1", "sweep_T_s", "T_s"), ("mrac", "sweep_gamma", "Gamma"))
    ):
        for k, val in enumerate(ds[coord].values):
            err = ds[f"sweep_{kind}_error"].values[k]
            axes[0, j].semilogy(t, np.abs(err) + 1e-12, lw=0.8, label=f"{label} = {val:g}")
            axes[1, j].plot(t, ds[f"sweep_{kind}_u"].values[k], lw=0.8, label=f"{label} = {val:g}")
        axes[0, j].set(title=f"{kind}: |y - y_des|", ylabel="error")
        axes[1, j].set(title=f"{kind}: control u", xlabel="time (s)", ylabel="u")
        axes[0, j].legend(loc="upper right", fontsize="small")
        axes[1, j].legend(loc="upper right", fontsize="small")
    paths.append(save_figure(fig, figures_dir / "fig_adaptation_sweep.png"))
    return paths
