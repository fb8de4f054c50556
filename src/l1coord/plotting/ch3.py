"""Figures of the chapter-3 scenarios (``ch3-ltv-stabilize``, ``-track``, ``-estimate``)."""

from __future__ import annotations

import os
import pathlib
from typing import TYPE_CHECKING

import numpy as np

from .common import new_figure, save_figure

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["plot_ch3_stabilize", "plot_ch3_track", "plot_ch3_estimate"]

_STYLES = ("-", "--", ":", "-.")


def plot_ch3_stabilize(ds: xr.Dataset, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """States per case; transformed closed-loop coefficients vs desired; counterexample norms."""
    figures_dir = pathlib.Path(figures_dir)
    t = ds["time"].values
    cases = [str(c) for c in ds["case"].values]
    n = ds.sizes["state"]
    paths = []

    fig, axes = new_figure(n, 1, height=2.4)
    for i in range(n):
        ax = axes[i, 0]
        for c, style in zip(cases, _STYLES):
            ax.plot(t, ds["x"].sel(case=c).values[:, i], style, label=c)
        ax.set(ylabel=f"x{i + 1}")
        ax.legend(loc="upper right", fontsize="small")
    axes[-1, 0].set(xlabel="time (s)")
    axes[0, 0].set(title="States: LTV assignment, no cancellation, frozen-time placement")
    paths.append(save_figure(fig, figures_dir / "ch3_stabilize_states.png"))

    coef = ds["coefficients"]
    desired = ds["desired_coefficients"].values
    k = ds.sizes["coefficient"]
    fig, axes = new_figure(k, 1, height=2.4)
    for j in range(k):
        ax = axes[j, 0]
        for c in ("ltv", "frozen"):
            ax.plot(t, coef.sel(case=c).values[:, j], label=c)
        ax.axhline(desired[j], color="k", ls="--", lw=0.8, label="desired")
        ax.set(ylabel=f"p{j}(t)")
        ax.legend(loc="upper right", fontsize="small")
    axes[0, 0].set(title="Last-row coefficients of (T A_cl + T') T^-1")
    axes[-1, 0].set(xlabel="time (s)")
    paths.append(save_figure(fig, figures_dir / "ch3_stabilize_coefficients.png"))

    fig, axes = new_figure()
    ax = axes[0, 0]
    for c, style in zip([str(c) for c in ds["counterexample_case"].values], _STYLES):
        x = ds["counterexample_x"].sel(counterexample_case=c).values
        ax.semilogy(t, np.linalg.norm(x, axis=1), style, label=c)
    ax.semilogy(t, np.exp(0.5 * t), "k:", lw=0.8, label="e^(t/2)")
    ax.set(
        xlabel="time (s)",
        ylabel="|x|",
        title="Markus-Yamabe plant: frozen-time placement vs LTV assignment",
    )
    ax.legend(loc="upper left")
    paths.append(save_figure(fig, figures_dir / "ch3_stabilize_counterexample.png"))
    return paths


def plot_ch3_track(ds: xr.Dataset, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """Outputs vs reference; max tracking error vs rate; tracking error over time per rate."""
    figures_dir = pathlib.Path(figures_dir)
    t = ds["time"].values
    paths = []

    fig, axes = new_figure()
    ax = axes[0, 0]
    for c, style in zip([str(c) for c in ds["case"].values], _STYLES):
        ax.plot(t, ds["y"].sel(case=c).values, style, label=f"y ({c})")
    ax.plot(t, ds["r"].values, "k:", label="r")
    ax.set(xlabel="time (s)", ylabel="y = x1", title="Practical tracking of a constant reference")
    ax.legend(loc="lower right")
    paths.append(save_figure(fig, figures_dir / "ch3_track_outputs.png"))

    rates = ds["rate"].values
    after = t >= float(ds.attrs.get("transient", 0.0))
    err = np.nanmax(np.abs(ds["tracking_error_sweep"].values[:, after]), axis=1)
    fig, axes = new_figure()
    ax = axes[0, 0]
    ax.plot(rates, err, "o-", label="max |y - r| after the transient")
    ax.set(
        xlabel="rate of variation omega (rad/s)",
        ylabel="tracking error",
        title="Tracking error grows with the rate of variation",
    )
    ax.legend(loc="upper left")
    paths.append(save_figure(fig, figures_dir / "ch3_track_error_vs_rate.png"))

    fig, axes = new_figure()
    ax = axes[0, 0]
    for i, w in enumerate(rates):
        ax.semilogy(t, np.abs(ds["tracking_error_sweep"].values[i]) + 1e-16, label=f"omega = {w:g}")
    ax.set(xlabel="time (s)", ylabel="|y - r|", title="Tracking error for each rate")
    ax.legend(loc="upper right", fontsize="small")
    paths.append(save_figure(fig, figures_dir / "ch3_track_error_sweep.png"))
    return paths


def plot_ch3_estimate(ds: xr.Dataset, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """Estimate vs disturbance; estimation error; canonical-state norm per case."""
    figures_dir = pathlib.Path(figures_dir)
    t = ds["time"].values
    n = ds.sizes["state"]
    d = ds["d"].values
    d_hat = ds["d_hat"].sel(case="estimate").values
    paths = []

    fig, axes = new_figure(n, 1, height=2.4)
    for i in range(n):
        ax = axes[i, 0]
        ax.plot(t, d[:, i], label=f"d{i + 1}")
        ax.plot(t, d_hat[:, i], "--", label=f"d_hat{i + 1}")
        ax.legend(loc="upper right", fontsize="small")
    axes[0, 0].set(title="Disturbance and its piecewise-constant estimate")
    axes[-1, 0].set(xlabel="time (s)")
    paths.append(save_figure(fig, figures_dir / "ch3_estimate_disturbance.png"))

    fig, axes = new_figure()
    ax = axes[0, 0]
    ax.plot(t, np.linalg.norm(d_hat - d, axis=1))
    ax.set(xlabel="time (s)", ylabel="|d_hat - d|", title="Estimation error")
    paths.append(save_figure(fig, figures_dir / "ch3_estimate_error.png"))

    fig, axes = new_figure()
    ax = axes[0, 0]
    for c, style in zip([str(c) for c in ds["case"].values], _STYLES):
        ax.semilogy(t, np.linalg.norm(ds["xi"].sel(case=c).values, axis=1) + 1e-16, style, label=c)
    ax.set(
        xlabel="time (s)",
        ylabel="|xi|",
        title="Canonical state: estimated, known and no cancellation",
    )
    ax.legend(loc="upper right")
    paths.append(save_figure(fig, figures_dir / "ch3_estimate_states.png"))
    return paths
