"""Scenario ``ch3-ltv-track``: practical tracking for slowly varying LTV plants (section 3.2.2).

See :mod:`l1coord.scenarios.ch3`.
"""

from __future__ import annotations

import os

import numpy as np
import xarray as xr

from ..ltv import TrackingDesign
from ..ltv.engine import build_controller
from ..plotting.ch3 import plot_ch3_track
from .ch3_common import (
    EXAMPLE_NOTE,
    UNCERTAIN,
    build_example,
    case_status,
    dataset_attrs,
    ltv_params,
    pad,
    run_loop,
    table_grid,
    total_timing,
)
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = ["CH3_TRACK"]


TRACK_PARAMS = {
    **ltv_params("three_state", 0.5, 10.0),
    "reference": Param(1.0, "float", "constant reference r for y = x_1", our_choice=True),
    "rates": Param(
        (0.125, 0.25, 0.5, 0.75),
        "floats",
        "rates omega of the sweep [rad/s] "
        "(avoid exactly 0 and 1: they change the expressions' structure and "
        "compile another loop)",
        our_choice=True,
    ),
    "transient": Param(
        3.0,
        "float",
        "errors 'after the transient' start here [s] (clipped to half the horizon)",
        our_choice=True,
    ),
}
TRACK_CASES = ("ltv", "no_cancellation")


def run_track(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Tracking at the nominal rate (two cases) and the sweep over ``rates``."""
    values = spec.sampled_values(seed)
    grid = table_grid(values)
    r = values["reference"]
    t_after = min(values["transient"], 0.5 * values["t_final"])

    def one(omega, cancel):
        ex = build_example(values, omega)
        design = ex.design()
        tr = TrackingDesign(design, ex.output, cancel_disturbance=cancel)
        res = run_loop(
            ex, build_controller(design, "track", grid, T_s=values["h"], tracking=tr), values, r
        )
        return ex, design, tr, res

    cases = {c: one(values["omega"], c == "ltv") for c in TRACK_CASES}
    sweep = [one(w, True) for w in values["rates"]]
    t = cases["ltv"][3].time
    k = t.size
    bound_grid = np.linspace(0.0, values["t_final"], 201)

    def err(res, ex):
        return pad(res["x"] @ ex.output.T - r, k)[:, 0]

    sweep_err = np.stack([err(s[3], s[0]) for s in sweep])
    bounds = [s[2].error_bound(bound_grid, [r]) for s in sweep]
    envelopes = []
    for (_, _, tr, res), b in zip(sweep, bounds):
        e0 = float(np.linalg.norm(tr.canonical_error(res.time[:1], res["x"][:1], [r])[0]))
        envelopes.append(pad(b.envelope(res.time, e0), k))
    ds = xr.Dataset(
        {
            "x": (
                ("case", "time", "state"),
                np.stack([pad(c[3]["x"], k) for c in cases.values()]),
            ),
            "u": (
                ("case", "time", "input"),
                np.stack([pad(c[3]["u"], k) for c in cases.values()]),
            ),
            "y": (("case", "time"), np.stack([err(c[3], c[0]) + r for c in cases.values()])),
            "r": (("time",), np.full(k, r)),
            "gain": (
                ("case", "time", "gain_entry"),
                np.stack([pad(c[3]["gain"], k) for c in cases.values()]),
            ),
            "tracking_error_sweep": (("rate", "time"), sweep_err),
            "error_bound_sweep": (("rate", "time"), np.stack(envelopes)),
            "asymptotic_bound": (("rate",), [b.asymptotic for b in bounds]),
        },
        coords={
            "time": ("time", t, {"units": "s"}),
            "case": list(TRACK_CASES),
            "rate": ("rate", list(values["rates"]), {"units": "rad/s"}),
        },
        attrs=dataset_attrs(
            spec, seed, values, {"example": values["example"], "transient": t_after}
        ),
    )
    after = t >= t_after
    metrics = {
        "transient_s": t_after,
        "case_status": {c: v[3].status.value for c, v in cases.items()},
    }
    for i, c in enumerate(TRACK_CASES):
        e = ds["y"].values[i] - r
        metrics[c] = {"max_abs_tracking_error_after_transient": float(np.nanmax(np.abs(e[after])))}
    metrics["sweep"] = {
        "rates": list(values["rates"]),
        "max_abs_tracking_error_after_transient": [
            float(np.nanmax(np.abs(e[after]))) for e in sweep_err
        ],
        "asymptotic_bound": [b.asymptotic for b in bounds],
        "bound_holds_everywhere": [
            bool(np.all(np.abs(e[np.isfinite(e)]) <= env[np.isfinite(e)] + 1e-9))
            for e, env in zip(sweep_err, envelopes)
        ],
        "status": [s[3].status.value for s in sweep],
    }
    metrics["sampled_parameters"] = {u.name: values[u.name] for u in spec.uncertain}
    allres = {
        **{c: v[3] for c, v in cases.items()},
        **{f"rate {w}": s[3] for w, s in zip(values["rates"], sweep)},
    }
    status, message = case_status(allres, "ltv")
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=total_timing(allres.values()),
    )


def checks_track(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties of ``ch3-ltv-track``."""
    m = outcome.metrics
    if not m or any(s != "success" for s in m["sweep"]["status"]):
        return [("run completes", outcome.status, False)]
    errs = m["sweep"]["max_abs_tracking_error_after_transient"]
    rates = m["sweep"]["rates"]
    order = np.argsort(rates)
    e_sorted = np.asarray(errs)[order]
    return [
        (
            "tracking error after the transient grows with the rate of variation",
            ", ".join(f"{rates[i]:g}: {errs[i]:.3g}" for i in order),
            bool(np.all(np.diff(e_sorted) > 0)),
        ),
        (
            "|y - r| stays below the stated bound at every time, for every rate",
            str(m["sweep"]["bound_holds_everywhere"]),
            all(m["sweep"]["bound_holds_everywhere"]),
        ),
        (
            "with cancellation the error is smaller than without",
            f"{m['ltv']['max_abs_tracking_error_after_transient']:.3g} vs "
            f"{m['no_cancellation']['max_abs_tracking_error_after_transient']:.3g}",
            m["ltv"]["max_abs_tracking_error_after_transient"]
            < m["no_cancellation"]["max_abs_tracking_error_after_transient"],
        ),
    ]


def _plot_track(outcome: ScenarioOutcome, figures_dir: str | os.PathLike) -> list:
    return plot_ch3_track(outcome.dataset, figures_dir)


CH3_TRACK = ScenarioSpec(
    id="ch3-ltv-track",
    title="Practical tracking for slowly varying LTV plants",
    chapter="3.2.2",
    figures=(),
    equations=(
        "u = -K x + F r - sum G~_a d^(a)",
        "F = Gamma^-1 H^-1, H = -C T^-1 C_b^-1 E",
        "|y - r| <= sup||C T^-1|| (c e^(-lambda t) |e0| + (c/lambda) sup|C_b^-1 E v'|)",
    ),
    reproduces="y tracks a constant reference with an error that grows with the rate of "
    "variation of the plant and stays below the stated bound",
    params=TRACK_PARAMS,
    runner=run_track,
    plotter=_plot_track,
    outputs=(
        "result.nc",
        "metrics.json",
        "figures/ch3_track_outputs.png",
        "figures/ch3_track_error_vs_rate.png",
        "figures/ch3_track_error_sweep.png",
    ),
    uncertain=UNCERTAIN,
    checks=checks_track,
    notes=(
        EXAMPLE_NOTE,
        "The tracking design (frozen-time DC-gain feed-forward) is our "
        "choice (l1coord.ltv.tracking); its bound is conservative.",
    ),
    quick={"t_final": 8.0},
)
