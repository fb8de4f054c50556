"""Scenario ``ch3-ltv-estimate``: adaptive disturbance estimation for LTV plants (section 3.3).

See :mod:`l1coord.scenarios.ch3`.
"""

from __future__ import annotations

import os

import numpy as np
import xarray as xr

from ..ltv import DisturbanceEstimator
from ..ltv.engine import build_controller
from ..ltv.estimator import estimate_error_bound, estimate_identity
from ..plotting.ch3 import plot_ch3_estimate
from .ch3_common import (
    EXAMPLE_NOTE,
    HOLD_NOTE,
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

__all__ = ["CH3_ESTIMATE"]


EST_PARAMS = {
    **ltv_params("two_state", 1.0, 10.0),
    "T_s": Param(
        0.01, "float", "adaptation period of the piecewise-constant law [s]", our_choice=True
    ),
    "a_s": Param(-10.0, "float", "predictor matrix A_s = a_s I (a_s < 0)", our_choice=True),
    "filter_bandwidth": Param(
        20.0,
        "float",
        "omega_f of the derivative filter (omega_f/(s + omega_f))^N [rad/s]",
        our_choice=True,
    ),
    "transient": Param(
        5.0,
        "float",
        "errors 'after the transient' start here [s] (clipped to half the horizon)",
        our_choice=True,
    ),
}
EST_CASES = ("estimate", "known", "no_estimator")
_EST_VARIANT = {"estimate": "estimate", "known": "cancel", "no_estimator": "no_cancellation"}


def run_estimate(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Estimated, known and no cancellation on the example."""
    values = spec.sampled_values(seed)
    ex = build_example(values)
    design = ex.design()
    grid = table_grid(values)
    n = ex.plant.n_states
    est = DisturbanceEstimator(
        values["a_s"] * np.eye(n),
        values["T_s"],
        filter_bandwidth=values["filter_bandwidth"],
        filter_order=design.max_index,
    )
    results = {}
    for c in EST_CASES:
        ctrl = build_controller(
            design,
            _EST_VARIANT[c],
            grid,
            T_s=values["T_s"],
            estimator=est if c == "estimate" else None,
        )
        results[c] = run_loop(ex, ctrl, values)
    t = results["estimate"].time
    k = t.size
    d_true = design.plant.values("d", t)[..., 0]

    def stack(name):
        return np.stack([pad(results[c][name], k) for c in EST_CASES])

    xi = np.stack(
        [pad(design.canonical_state(results[c].time, results[c]["x"]), k) for c in EST_CASES]
    )
    ds = xr.Dataset(
        {
            "x": (("case", "time", "state"), stack("x")),
            "u": (("case", "time", "input"), stack("u")),
            "d_hat": (("case", "time", "state"), stack("d_hat")),
            "d_filtered": (("time", "filter_state"), pad(results["estimate"]["d_filtered"], k)),
            "xi": (("case", "time", "state"), xi),
            "d": (("time", "state"), d_true),
        },
        coords={"time": ("time", t, {"units": "s"}), "case": list(EST_CASES)},
        attrs=dataset_attrs(spec, seed, values, {"example": ex.name, "T_s": values["T_s"]}),
    )
    t_after = min(values["transient"], 0.5 * values["t_final"])
    d_hat = ds["d_hat"].values[0]
    err = np.linalg.norm(d_hat - d_true, axis=1)
    dense = np.linspace(0.0, values["t_final"], 2001)
    dd = design.plant.derivatives("d", dense, 1)[..., 0]
    bound = estimate_error_bound(
        est, float(np.linalg.norm(dd[0], axis=1).max()), float(np.linalg.norm(dd[1], axis=1).max())
    )
    Ts = values["T_s"]
    steps = np.rint(t / Ts)
    at_samples = (np.abs(t - steps * Ts) < 1e-9) & (t >= Ts - 1e-12)
    ident = estimate_identity(est, lambda s: design.plant.d(s), t[at_samples])
    ident_err = float(np.abs(d_hat[at_samples] - ident).max()) if ident.size else float("nan")
    sel = t >= max(Ts, 1e-12)
    metrics = {
        "case_status": {c: r.status.value for c, r in results.items()},
        "max_estimation_error": float(err[sel].max()) if sel.any() else float("nan"),
        "estimation_error_bound": bound,
        "max_estimation_error_after_transient": float(err[t >= t_after].max()),
        "identity_max_error": ident_err,
        "transient_s": t_after,
    }
    for i, c in enumerate(EST_CASES):
        metrics[c] = {
            "final_norm_xi": float(np.linalg.norm(xi[i][-1])),
            "max_norm_xi_after_transient": float(
                np.nanmax(np.linalg.norm(xi[i][t >= t_after], axis=1))
            ),
        }
    metrics["sampled_parameters"] = {u.name: values[u.name] for u in spec.uncertain}
    status, message = case_status(results, "estimate")
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=total_timing(results.values()),
    )


def checks_estimate(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties of ``ch3-ltv-estimate``."""
    m = outcome.metrics
    if not m or any(s != "success" for s in m["case_status"].values()):
        return [("run completes", outcome.status, False)]
    scale = float(np.nanmax(np.abs(outcome.dataset["d"].values)))
    e, k, n = (m[c]["max_norm_xi_after_transient"] for c in EST_CASES)
    return [
        (
            "estimate equals the exact identity Phi^-1 e^(A_s T_s) int e^(A_s(T_s-s)) d ds at "
            "every sample (to 1e-4 relative)",
            f"{m['identity_max_error']:.2e}",
            m["identity_max_error"] < 1e-4 * scale,
        ),
        (
            "estimation error below the stated bound after the first sample",
            f"{m['max_estimation_error']:.4f} <= {m['estimation_error_bound']:.4f}",
            m["max_estimation_error"] <= m["estimation_error_bound"],
        ),
        (
            "estimated cancellation: |xi| after the transient well below no estimator's "
            "(< 1/3) and above the known-d case's",
            f"{e:.3g} (known {k:.3g}, none {n:.3g})",
            k < e < n / 3.0,
        ),
    ]


def _plot_estimate(outcome: ScenarioOutcome, figures_dir: str | os.PathLike) -> list:
    return plot_ch3_estimate(outcome.dataset, figures_dir)


CH3_ESTIMATE = ScenarioSpec(
    id="ch3-ltv-estimate",
    title="Adaptive disturbance estimation for LTV plants",
    chapter="3.3",
    figures=(),
    equations=(
        "xhat' = A(t) x + B(t) u + d_hat + A_s (xhat - x)",
        "d_hat = -Phi_s(T_s)^-1 e^(A_s T_s) xtilde(i T_s)",
    ),
    reproduces="the piecewise-constant estimate tracks d within the stated bound and its "
    "cancellation nearly recovers the known-d loop",
    params=EST_PARAMS,
    runner=run_estimate,
    plotter=_plot_estimate,
    outputs=(
        "result.nc",
        "metrics.json",
        "figures/ch3_estimate_disturbance.png",
        "figures/ch3_estimate_error.png",
        "figures/ch3_estimate_states.png",
    ),
    uncertain=UNCERTAIN,
    checks=checks_estimate,
    notes=(
        EXAMPLE_NOTE,
        HOLD_NOTE,
        "The derivative filter (omega_f/(s + omega_f))^N of the "
        "estimate is our choice (l1coord.ltv.estimator).",
    ),
    quick={"t_final": 8.0},
)
