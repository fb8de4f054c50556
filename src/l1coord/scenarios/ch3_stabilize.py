"""Scenario ``ch3-ltv-stabilize``: time-varying eigenvalue assignment with disturbance
cancellation (section 3.2.1).

See :mod:`l1coord.scenarios.ch3`.
"""

from __future__ import annotations

import os

import numpy as np
import xarray as xr

from ..ltv import examples
from ..ltv.engine import build_controller, closed_loop_coefficients
from ..plotting.ch3 import plot_ch3_stabilize
from .ch3_common import (
    EXAMPLE_NOTE,
    HOLD_NOTE,
    UNCERTAIN,
    build_example,
    case_status,
    dataset_attrs,
    decay_rate,
    fit_window,
    ltv_params,
    pad,
    run_loop,
    table_grid,
    total_timing,
)
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = ["CH3_STABILIZE"]


STAB_PARAMS = {
    **ltv_params("two_state", 1.0, 10.0),
    "decay_window": Param(
        (1.0, 3.0),
        "floats",
        "window (t1, t2) [s] of the decay-rate fit of |xi| (clipped to the horizon)",
        our_choice=True,
    ),
    "counterexample_window": Param(
        (2.0, 10.0),
        "floats",
        "window [s] of the rate fits of the Markus-Yamabe runs",
        our_choice=True,
    ),
}
STAB_CASES = ("ltv", "no_cancellation", "frozen")
_STAB_VARIANT = {"ltv": "cancel", "no_cancellation": "no_cancellation", "frozen": "frozen"}
MY_CASES = ("ltv", "frozen")


def run_stabilize(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run the three cases on the example and the two on the Markus-Yamabe plant."""
    values = spec.sampled_values(seed)
    ex = build_example(values)
    design = ex.design()
    grid = table_grid(values)
    results = {}
    for case in STAB_CASES:
        ctrl = build_controller(design, _STAB_VARIANT[case], grid, T_s=values["h"])
        results[case] = run_loop(ex, ctrl, values)
    my = examples.markus_yamabe()
    my_design = my.design()
    my_results = {
        case: run_loop(
            my, build_controller(my_design, _STAB_VARIANT[case], grid, T_s=values["h"]), values
        )
        for case in MY_CASES
    }
    t = results["ltv"].time
    k = t.size
    desired = design.polynomials[0].p
    n = ex.plant.n_states

    def stack(res, case_names, des, name):
        out = []
        for c in case_names:
            r = res[c]
            if name == "xi":
                ok = r.time.size
                xi = (
                    des.canonical_state(r.time, r["x"], disturbance=des.plant.d is not None)
                    if ok
                    else np.zeros((0, n))
                )
                out.append(pad(xi, k))
            elif name == "coefficients":
                out.append(pad(closed_loop_coefficients(des, r.time, r["gain"]), k))
            else:
                out.append(pad(r[name], k))
        return np.stack(out)

    ds = xr.Dataset(
        {
            "x": (("case", "time", "state"), stack(results, STAB_CASES, design, "x")),
            "u": (("case", "time", "input"), stack(results, STAB_CASES, design, "u")),
            "xi": (("case", "time", "state"), stack(results, STAB_CASES, design, "xi")),
            "gain": (("case", "time", "gain_entry"), stack(results, STAB_CASES, design, "gain")),
            "coefficients": (
                ("case", "time", "coefficient"),
                stack(results, STAB_CASES, design, "coefficients"),
            ),
            "desired_coefficients": (("coefficient",), desired),
            "counterexample_x": (
                ("counterexample_case", "time", "state"),
                stack(my_results, MY_CASES, my_design, "x"),
            ),
            "counterexample_xi": (
                ("counterexample_case", "time", "state"),
                stack(my_results, MY_CASES, my_design, "xi"),
            ),
            "counterexample_coefficients": (
                ("counterexample_case", "time", "coefficient"),
                stack(my_results, MY_CASES, my_design, "coefficients"),
            ),
            "counterexample_desired": (("coefficient",), my_design.polynomials[0].p),
        },
        coords={
            "time": ("time", t, {"units": "s"}),
            "case": list(STAB_CASES),
            "counterexample_case": list(MY_CASES),
        },
        attrs=dataset_attrs(spec, seed, values, {"example": ex.name}),
    )
    win = fit_window(values, "decay_window")
    my_win = fit_window(values, "counterexample_window")
    assigned = float(-np.max(np.roots(design.polynomials[0].coefficients).real))
    my_assigned = float(-np.max(my_design.polynomials[0].roots.real))
    metrics = {
        "assigned_decay_rate": assigned,
        "decay_window": list(win),
        "case_status": {c: r.status.value for c, r in results.items()},
    }
    for i, c in enumerate(STAB_CASES):
        xi = ds["xi"].values[i]
        x = ds["x"].values[i]
        last = np.where(np.isfinite(x[:, 0]))[0]
        j = int(last[-1]) if last.size else 0
        metrics[c] = {
            "status": results[c].status.value,
            "xi_decay_rate": -decay_rate(t, xi, win),
            "final_norm_x": float(np.linalg.norm(x[j])),
            "final_norm_xi": float(np.linalg.norm(xi[j])),
            "max_coefficient_deviation": float(
                np.nanmax(np.abs(ds["coefficients"].values[i] - desired))
            ),
        }
    metrics["counterexample"] = {"assigned_decay_rate": my_assigned, "window": list(my_win)}
    for i, c in enumerate(MY_CASES):
        x = ds["counterexample_x"].values[i]
        metrics["counterexample"][c] = {
            "status": my_results[c].status.value,
            "growth_rate_x": decay_rate(t, x, my_win),
            "final_norm_x": float(np.linalg.norm(x[np.isfinite(x[:, 0])][-1])),
            "max_abs_gain": float(np.nanmax(np.abs(my_results[c]["gain"]))),
        }
    metrics["sampled_parameters"] = {u.name: values[u.name] for u in spec.uncertain}
    status, message = case_status(
        {**results, **{f"counterexample {k}": v for k, v in my_results.items()}}, "ltv"
    )
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=total_timing([*results.values(), *my_results.values()]),
    )


def checks_stabilize(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties of ``ch3-ltv-stabilize``."""
    m = outcome.metrics
    if not m or outcome.status != "success" or m["ltv"]["status"] != "success":
        return [("run completes", outcome.status, False)]
    ltv, noc, fro = m["ltv"], m["no_cancellation"], m["frozen"]
    scale = float(np.max(np.abs(outcome.dataset["desired_coefficients"].values)))
    a = m["assigned_decay_rate"]
    ce = m["counterexample"]
    return [
        (
            "LTV loop: transformed closed-loop coefficients (T A_cl + T') T^-1 equal the desired "
            "ones (max deviation < 1e-6 relative)",
            f"{ltv['max_coefficient_deviation']:.2e}",
            ltv["max_coefficient_deviation"] < 1e-6 * scale,
        ),
        (
            "frozen-time gain: the transformed coefficients vary (deviation > 1e-3 relative)",
            f"{fro['max_coefficient_deviation']:.3g}",
            fro["max_coefficient_deviation"] > 1e-3 * scale,
        ),
        (
            f"LTV loop: |xi| decays at the assigned rate {a:g} (within 10 %)",
            f"{ltv['xi_decay_rate']:.4f}",
            abs(ltv["xi_decay_rate"] - a) < 0.1 * a,
        ),
        (
            "cancellation: final |xi| below 1e-2 and below the uncancelled run's",
            f"{ltv['final_norm_xi']:.2e} vs {noc['final_norm_xi']:.2e}",
            ltv["final_norm_xi"] < 1e-2 and ltv["final_norm_xi"] < noc["final_norm_xi"],
        ),
        (
            "Markus-Yamabe: frozen-time placement grows (rate > 0, exact 0.5)",
            f"{ce['frozen']['growth_rate_x']:.4f}",
            ce["frozen"]["growth_rate_x"] > 0.0,
        ),
        (
            "Markus-Yamabe: the LTV design decays (rate < 0)",
            f"{ce['ltv']['growth_rate_x']:.4f} ({ce['ltv']['status']})",
            ce["ltv"]["status"] == "success" and ce["ltv"]["growth_rate_x"] < 0.0,
        ),
    ]


def _plot_stabilize(outcome: ScenarioOutcome, figures_dir: str | os.PathLike) -> list:
    return plot_ch3_stabilize(outcome.dataset, figures_dir)


CH3_STABILIZE = ScenarioSpec(
    id="ch3-ltv-stabilize",
    title="Time-varying eigenvalue assignment with disturbance cancellation",
    chapter="3.2.1",
    figures=(),
    equations=(
        "controllability vectors q_(k+1) = A q_k - q_k'",
        "t_(k+1) = t_k A + t_k'",
        "k^T = t_(n+1) + sum p_i t_(i+1)",
        "xi' = companion(p) xi",
    ),
    reproduces="the LTV loop is exactly the assigned LTI loop in canonical coordinates and the "
    "known disturbance is cancelled; frozen-time placement is not, and on the "
    "Markus-Yamabe plant it is unstable",
    params=STAB_PARAMS,
    runner=run_stabilize,
    plotter=_plot_stabilize,
    outputs=(
        "result.nc",
        "metrics.json",
        "figures/ch3_stabilize_states.png",
        "figures/ch3_stabilize_coefficients.png",
        "figures/ch3_stabilize_counterexample.png",
    ),
    uncertain=UNCERTAIN,
    checks=checks_stabilize,
    notes=(EXAMPLE_NOTE, HOLD_NOTE),
    quick={"t_final": 6.0},
)
