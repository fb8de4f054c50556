"""The three figures of section 2.4: outputs against references, internal states, controls."""

from __future__ import annotations

import os
import pathlib
from typing import TYPE_CHECKING

from .common import new_figure, save_figure

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["plot_ch2"]


def plot_ch2(ds: xr.Dataset, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """Figures 2.4.1-2.4.3 from a ``ch2-mimo`` dataset (variables ``y, r, x, u``)."""
    figures_dir = pathlib.Path(figures_dir)
    t = ds["time"].values
    paths = []

    fig, axes = new_figure(1, 2, width=5.2, height=3.6)
    for i in range(2):
        ax = axes[0, i]
        ax.plot(t, ds["y"].values[:, i], label=f"y{i + 1}")
        ax.plot(t, ds["r"].values[:, i], "--", label="reference signal")
        ax.set(
            xlabel="time (s)",
            ylabel="response",
            title=f"Response of system output y{i + 1}",
            ylim=(-1.5, 1.5),
        )
        ax.legend(loc="upper right")
    paths.append(save_figure(fig, figures_dir / "fig_2_4_1_outputs.png"))

    fig, axes = new_figure()
    ax = axes[0, 0]
    ax.plot(t, ds["x"].values[:, 2], label="x3")
    ax.plot(t, ds["x"].values[:, 3], "--", label="x4")
    ax.set(
        xlabel="time (s)",
        ylabel="response",
        title="Response of system states x3, x4",
        ylim=(-1.5, 1.5),
    )
    ax.legend(loc="upper right")
    paths.append(save_figure(fig, figures_dir / "fig_2_4_2_internal_states.png"))

    fig, axes = new_figure()
    ax = axes[0, 0]
    ax.plot(t, ds["u"].values[:, 0], label="u1")
    ax.plot(t, ds["u"].values[:, 1], "--", label="u2")
    ax.set(xlabel="time (s)", ylabel="control signal", title="Control signal input", ylim=(-10, 25))
    ax.legend(loc="upper right")
    paths.append(save_figure(fig, figures_dir / "fig_2_4_3_controls.png"))
    return paths
