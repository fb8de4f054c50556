"""Figure of the ``l1-delay-margin`` scenario: delay margin against adaptation speed."""

from __future__ import annotations

import os
import pathlib
from typing import TYPE_CHECKING

from .common import new_figure, save_figure

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["plot_delay_margin"]


def plot_delay_margin(ds: xr.Dataset, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """``fig_delay_margin.png``: one row per plant, one column per swept parameter.

    Markers: simulated margins; dashed line: the nominal controller's simulated
    margin; dotted (chapter 2): the analytic margin of the linear controller
    that L1 tends to as ``T_s -> 0``, at the operating point.
    """
    fig, axes = new_figure(2, 3, width=4.2, height=3.2)
    ms = 1e3  # plot in milliseconds
    a = ds.attrs

    def ref_lines(ax, nominal, equivalent=None):
        ax.axhline(nominal * ms, ls="--", color="k", lw=1, label="nominal controller")
        if equivalent is not None:
            ax.axhline(
                equivalent * ms,
                ls=":",
                color="C3",
                lw=1.2,
                label="T_s -> 0 linear controller (analytic)",
            )

    ax = axes[0, 0]
    ax.semilogx(
        1.0 / ds["ch2_T_s"].values,
        ds["ch2_l1_margin_T_s"].values * ms,
        "o-",
        label=f"L1, k = {a['ch2_k_held']:g}",
    )
    ref_lines(ax, a["ch2_nominal_margin_s"], a["ch2_equivalent_k_held_s"])
    ax.set(title="chapter 2: L1 over T_s", xlabel="1 / T_s (1/s)", ylabel="delay margin (ms)")
    ax = axes[0, 1]
    ax.semilogx(
        ds["ch2_k"].values,
        ds["ch2_l1_margin_k"].values * ms,
        "o-",
        label=f"L1, T_s = {a['ch2_T_s_held']:g} s",
    )
    ax.semilogx(
        ds["ch2_k"].values,
        ds["ch2_equivalent_margin_k"].values * ms,
        "s:",
        color="C3",
        label="T_s -> 0 linear controller (analytic)",
    )
    ref_lines(ax, a["ch2_nominal_margin_s"])
    ax.set(title="chapter 2: L1 over filter gain k", xlabel="k", ylabel="delay margin (ms)")
    ax = axes[0, 2]
    ax.text(
        0.5,
        0.5,
        "MRAC is not defined for the\nnon-affine chapter-2 plant",
        ha="center",
        va="center",
        transform=ax.transAxes,
    )
    ax.set(title="chapter 2: MRAC", xticks=[], yticks=[])

    ax = axes[1, 0]
    ax.semilogx(
        1.0 / ds["sf_T_s"].values,
        ds["sf_l1_margin_T_s"].values * ms,
        "o-",
        label="state-feedback L1",
    )
    ref_lines(ax, a["sf_nominal_margin_s"])
    ax.set(title="state feedback: L1 over T_s", xlabel="1 / T_s (1/s)", ylabel="delay margin (ms)")
    ax = axes[1, 1]
    ax.semilogx(
        ds["sf_K"].values,
        ds["sf_l1_margin_K"].values * ms,
        "o-",
        label=f"state-feedback L1, T_s = {a['sf_T_s_held']:g} s",
    )
    ref_lines(ax, a["sf_nominal_margin_s"])
    ax.set(title="state feedback: L1 over filter gain K", xlabel="K", ylabel="delay margin (ms)")
    ax = axes[1, 2]
    ax.semilogx(
        ds["sf_gamma"].values,
        ds["sf_mrac_margin_gamma"].values * ms,
        "o-",
        color="C2",
        label="MRAC",
    )
    ref_lines(ax, a["sf_nominal_margin_s"])
    ax.set(title="state feedback: MRAC over Gamma", xlabel="Gamma", ylabel="delay margin (ms)")
    from matplotlib.ticker import NullFormatter

    for ax, coord in ((axes[0, 1], "ch2_k"), (axes[1, 1], "sf_K")):
        vals = ds[coord].values
        ax.set_xticks(vals, [f"{v:g}" for v in vals])
        ax.xaxis.set_minor_formatter(NullFormatter())
    for ax in (axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1], axes[1, 2]):
        ax.set_ylim(bottom=0)
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, which="both", alpha=0.3)
    return [save_figure(fig, pathlib.Path(figures_dir) / "fig_delay_margin.png")]
