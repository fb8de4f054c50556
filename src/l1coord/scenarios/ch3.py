r"""Scenarios of chapter 3: eigenvalue assignment for LTV plants with disturbances.

All three run on the compiled engine (:mod:`l1coord.ltv.engine`) with the examples of
:mod:`l1coord.ltv.examples`, which are **our choice** (not the plants of the dissertation's
section 3.2.3): the 2-state plant :func:`~l1coord.ltv.examples.two_state` and the
3-state plant :func:`~l1coord.ltv.examples.three_state`, one coefficient
``a(t) = 1 + a1 sin(omega t)`` and every coefficient varying at the rate ``omega``, and a
biased sinusoidal disturbance.

* ``ch3-ltv-stabilize``: the time-varying Ackermann gain with cancellation of the known ``d``
  (case ``ltv``) against no cancellation (``no_cancellation``) and frozen-time pole placement
  (``frozen``); plus the Markus-Yamabe counterexample
  (:func:`~l1coord.ltv.examples.markus_yamabe`), where frozen-time placement leaves an
  unstable loop (``|x(t)| = e^(t/2)`` exactly) and the LTV design is stable.
* ``ch3-ltv-track``: the practical tracking design (frozen-time DC-gain feed-forward, our
  choice) with and without cancellation, and a sweep of the rate ``omega`` showing that the
  tracking error grows with the rate of variation, against the stated bound.
* ``ch3-ltv-estimate``: cancellation of the adaptive estimate (piecewise-constant law) against
  the known ``d`` and against no estimator; the estimate obeys the exact identity
  ``d_hat_(i+1) = Phi_s^-1 e^(A_s T_s) integral_0^T_s e^(A_s (T_s - s)) d(i T_s + s) ds``.
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from ..ltv import DisturbanceEstimator, TrackingDesign, examples
from ..ltv.engine import LTVEnginePlant, build_controller, closed_loop_coefficients
from ..ltv.estimator import estimate_error_bound, estimate_identity
from ..plotting.ch3 import plot_ch3_estimate, plot_ch3_stabilize, plot_ch3_track
from ..references import Constant
from ..sim import simulate
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

__all__ = [
    "CH3_STABILIZE",
    "CH3_TRACK",
    "CH3_ESTIMATE",
    "decay_rate",
]

EXAMPLE_NOTE = (
    "The LTV examples are our choice (l1coord.ltv.examples), not the plants of the "
    "dissertation's simulations (section 3.2.3). Coefficients vary as 1 + a1 sin(omega t); the "
    "disturbance is a biased sinusoid scaled by disturbance_scale."
)
HOLD_NOTE = (
    "The engine holds u over each step h (zero-order hold), so the cancellation is exact only "
    "up to O(h): the canonical state xi decays at the assigned rate down to a floor of order h."
)

_EXAMPLES = ("two_state", "three_state")


def _common(example: str, omega: float, t_final: float) -> dict:
    return {
        "example": Param(
            example, "str", "LTV example (l1coord.ltv.examples)", choices=_EXAMPLES, our_choice=True
        ),
        "omega": Param(
            omega, "float", "rate of variation of the coefficients [rad/s]", our_choice=True
        ),
        "amplitude": Param(
            0.5, "float", "a1 of the coefficient a(t) = 1 + a1 sin(omega t)", our_choice=True
        ),
        "disturbance_scale": Param(
            1.0, "float", "factor on the example's disturbance d(t)", our_choice=True
        ),
        "t_final": Param(t_final, "float", "horizon [s]"),
        "h": Param(1e-3, "float", "integration step [s] (u held over each step)", our_choice=True),
        "table_step": Param(
            0.01, "float", "grid step of the gain table [s] (a multiple of h)", our_choice=True
        ),
        "record_every": Param(10, "int", "keep every n-th step", our_choice=True),
    }


UNCERTAIN = (
    UncertainParameter("amplitude", "uniform", 0.3, 0.7, "our choice"),
    UncertainParameter("disturbance_scale", "uniform", 0.5, 1.5, "our choice"),
)


def _example(values: dict, omega: float | None = None, *, name: str | None = None):
    build = getattr(examples, name or values["example"])
    return build(
        omega=values["omega"] if omega is None else omega,
        amplitude=values["amplitude"],
        disturbance_scale=values["disturbance_scale"],
    )


def _grid(values: dict) -> np.ndarray:
    dt = values["table_step"]
    n = int(np.ceil((values["t_final"] + 2 * values["h"]) / dt - 1e-9)) + 1
    return dt * np.arange(n)


def _run(ex, ctrl, values, reference: float = 0.0, *, x0=None):
    plant = LTVEnginePlant(ex.plant, ex.x0 if x0 is None else x0)
    ref = Constant(np.full(ex.plant.n_inputs, float(reference)))
    return simulate(
        plant,
        ctrl,
        ref,
        t_final=values["t_final"],
        h=values["h"],
        record_every=values["record_every"],
        throw=False,
    )


def _pad(arr: np.ndarray, k: int) -> np.ndarray:
    out = np.full((k,) + arr.shape[1:], np.nan)
    out[: arr.shape[0]] = arr
    return out


def decay_rate(t: ArrayLike, values: ArrayLike, window: tuple[float, float]) -> float:
    r"""Least-squares slope of ``log|v(t)|`` over ``window = (t1, t2)`` (NaN if too short).

    ``|v| ~ c e^(-lambda t)`` gives ``-lambda``; a growing signal gives a positive slope.
    """
    t = np.asarray(t, dtype=float)
    norm = np.linalg.norm(np.asarray(values, dtype=float), axis=-1)
    sel = (t >= window[0]) & (t <= window[1]) & np.isfinite(norm) & (norm > 0)
    if sel.sum() < 3:
        return float("nan")
    return float(np.polyfit(t[sel], np.log(norm[sel]), 1)[0])


def _window(values, key):
    t1, t2 = values[key]
    return (min(t1, 0.25 * values["t_final"]), min(t2, values["t_final"]))


def _attrs(spec, seed, values, **extra):
    out = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "parameters": json.dumps(spec.describe()["parameters"]),
    }
    out.update(extra)
    return out


def _status(results, essential) -> tuple[str, str]:
    """Status of the run of case ``essential``; messages of every failed run (e.g. frozen)."""
    message = "; ".join(f"{k}: {r.message}" for k, r in results.items() if not r.ok)
    return results[essential].status.value, message


def _timing(results) -> dict:
    return {
        "compile_s": float(sum(r.attrs["timing"]["compile_s"] for r in results)),
        "simulate_s": float(sum(r.attrs["timing"]["simulate_s"] for r in results)),
    }


# ------------------------------------------------------------------------------ stabilize
STAB_PARAMS = {
    **_common("two_state", 1.0, 10.0),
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
    ex = _example(values)
    design = ex.design()
    grid = _grid(values)
    results = {}
    for case in STAB_CASES:
        ctrl = build_controller(design, _STAB_VARIANT[case], grid, T_s=values["h"])
        results[case] = _run(ex, ctrl, values)
    my = examples.markus_yamabe()
    my_design = my.design()
    my_results = {
        case: _run(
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
                out.append(_pad(xi, k))
            elif name == "coefficients":
                out.append(_pad(closed_loop_coefficients(des, r.time, r["gain"]), k))
            else:
                out.append(_pad(r[name], k))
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
        attrs=_attrs(spec, seed, values, example=ex.name),
    )
    win = _window(values, "decay_window")
    my_win = _window(values, "counterexample_window")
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
    status, message = _status(
        {**results, **{f"counterexample {k}": v for k, v in my_results.items()}}, "ltv"
    )
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=_timing([*results.values(), *my_results.values()]),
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


def _plot_stabilize(outcome: ScenarioOutcome, figures_dir):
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


# ------------------------------------------------------------------------------ track
TRACK_PARAMS = {
    **_common("three_state", 0.5, 10.0),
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
    grid = _grid(values)
    r = values["reference"]
    t_after = min(values["transient"], 0.5 * values["t_final"])

    def one(omega, cancel):
        ex = _example(values, omega)
        design = ex.design()
        tr = TrackingDesign(design, ex.output, cancel_disturbance=cancel)
        res = _run(
            ex, build_controller(design, "track", grid, T_s=values["h"], tracking=tr), values, r
        )
        return ex, design, tr, res

    cases = {c: one(values["omega"], c == "ltv") for c in TRACK_CASES}
    sweep = [one(w, True) for w in values["rates"]]
    t = cases["ltv"][3].time
    k = t.size
    bound_grid = np.linspace(0.0, values["t_final"], 201)

    def err(res, ex):
        return _pad(res["x"] @ ex.output.T - r, k)[:, 0]

    sweep_err = np.stack([err(s[3], s[0]) for s in sweep])
    bounds = [s[2].error_bound(bound_grid, [r]) for s in sweep]
    envelopes = []
    for (_, _, tr, res), b in zip(sweep, bounds):
        e0 = float(np.linalg.norm(tr.canonical_error(res.time[:1], res["x"][:1], [r])[0]))
        envelopes.append(_pad(b.envelope(res.time, e0), k))
    ds = xr.Dataset(
        {
            "x": (
                ("case", "time", "state"),
                np.stack([_pad(c[3]["x"], k) for c in cases.values()]),
            ),
            "u": (
                ("case", "time", "input"),
                np.stack([_pad(c[3]["u"], k) for c in cases.values()]),
            ),
            "y": (("case", "time"), np.stack([err(c[3], c[0]) + r for c in cases.values()])),
            "r": (("time",), np.full(k, r)),
            "gain": (
                ("case", "time", "gain_entry"),
                np.stack([_pad(c[3]["gain"], k) for c in cases.values()]),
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
        attrs=_attrs(spec, seed, values, example=values["example"], transient=t_after),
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
    status, message = _status(allres, "ltv")
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=_timing(allres.values()),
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


def _plot_track(outcome: ScenarioOutcome, figures_dir):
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


# ------------------------------------------------------------------------------ estimate
EST_PARAMS = {
    **_common("two_state", 1.0, 10.0),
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
    ex = _example(values)
    design = ex.design()
    grid = _grid(values)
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
        results[c] = _run(ex, ctrl, values)
    t = results["estimate"].time
    k = t.size
    d_true = design.plant.values("d", t)[..., 0]

    def stack(name):
        return np.stack([_pad(results[c][name], k) for c in EST_CASES])

    xi = np.stack(
        [_pad(design.canonical_state(results[c].time, results[c]["x"]), k) for c in EST_CASES]
    )
    ds = xr.Dataset(
        {
            "x": (("case", "time", "state"), stack("x")),
            "u": (("case", "time", "input"), stack("u")),
            "d_hat": (("case", "time", "state"), stack("d_hat")),
            "d_filtered": (("time", "filter_state"), _pad(results["estimate"]["d_filtered"], k)),
            "xi": (("case", "time", "state"), xi),
            "d": (("time", "state"), d_true),
        },
        coords={"time": ("time", t, {"units": "s"}), "case": list(EST_CASES)},
        attrs=_attrs(spec, seed, values, example=ex.name, T_s=values["T_s"]),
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
    status, message = _status(results, "estimate")
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=_timing(results.values()),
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


def _plot_estimate(outcome: ScenarioOutcome, figures_dir):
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
