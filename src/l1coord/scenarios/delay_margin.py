"""Scenario ``l1-delay-margin``: time-delay margin against adaptation speed.

Chapter 1 of the dissertation argues that traditional adaptive control trades
robustness for fast adaptation ("fast adaptation introduces high frequencies to
the control signals and increases the system's sensitivity to time delays")
while L1 adapts fast "without losing robustness", robustness being set by the
low-pass filter.  This scenario measures it: the time-delay margin of each
design by simulation (:func:`l1coord.analysis.simulated_delay_margin`), on

* the chapter-2 plant of section 2.4 (scenario ``ch2-mimo``) under the L1
  output-feedback controller over the adaptation period ``T_s`` (filter gain
  ``k`` held) and over ``k`` (``T_s`` held), with the nominal controller's margin
  as the reference line, and the analytic margin of the linear controller that L1
  tends to as ``T_s -> 0`` (:mod:`l1coord.analysis.equivalent`; Ioannou,
  Annaswamy, Narendra et al., IEEE TAC 2014) at the operating point; MRAC is not
  defined for this non-affine plant (:mod:`l1coord.l1.baselines`);
* the state-feedback example (scenario ``l1-state-feedback``) under state-feedback
  L1 over ``T_s`` and over its filter gain ``K``, and MRAC over ``Gamma``, with the
  nominal controller's margin as the reference line.

Criterion (stated, our choice): the ``"stability"`` rule of
:class:`l1coord.analysis.DelayCriterion`: a delay passes when the run stays
bounded and, over the last quarter of the horizon, the error stays within the
tolerance or still decays.  The chapter-2 runs regulate at the operating point
(reference amplitude 0 by default; error ``|y|``), where the margin of a linear
loop is ``PM / omega_c``; the state-feedback runs keep the example's persistent
disturbances and reference, and their error is the distance to the same loop's
run without delay, ``|y - y_undelayed|``.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

import numpy as np

from ..analysis import (
    DelayCriterion,
    controller_state_space,
    equilibrium_input,
    equivalent_linear,
    linearize,
    loop_margins,
    simulated_delay_margin,
)
from ..l1.baselines import nominal_output_feedback
from ..plotting.delay_margin import plot_delay_margin
from .ch2 import PARAMS as CH2_PARAMS
from .ch2 import build_ch2
from .l1_state_feedback import PARAMS as SF_PARAMS
from .l1_state_feedback import _l1, _mrac, build_trackers
from .spec import Param, ScenarioOutcome, ScenarioSpec

if TYPE_CHECKING:
    from ..l1.baselines import NominalController

__all__ = ["L1_DELAY_MARGIN", "ch2_nominal", "run_delay_margin", "checks_delay_margin"]

PARAMS = {
    "ch2_t_final": Param(8.0, "float", "horizon of each chapter-2 run [s]", our_choice=True),
    "ch2_h": Param(
        1e-5,
        "float",
        "integration step of the chapter-2 runs [s] (every T_s a multiple)",
        our_choice=True,
    ),
    "ch2_k": Param(80.0, "float", "filter gain k held in the T_s sweep (section 2.4's)"),
    "ch2_T_s": Param(1e-4, "float", "adaptation period held in the k sweep [s]", our_choice=True),
    "ch2_sweep_T_s": Param(
        (1e-3, 3e-4, 1e-4, 3e-5, 1e-5),
        "floats",
        "adaptation periods of the L1 sweep [s]",
        our_choice=True,
    ),
    "ch2_sweep_k": Param(
        (20.0, 40.0, 80.0, 160.0, 320.0), "floats", "filter gains of the L1 sweep", our_choice=True
    ),
    "ch2_amplitude": Param(
        0.0, "float", "reference amplitude (0: regulation at the operating point)", our_choice=True
    ),
    "ch2_tolerance": Param(
        1e-3, "float", "criterion tolerance on |y| (regulation) or |y - r|", our_choice=True
    ),
    "ch2_tau_max": Param(0.04, "float", "largest delay tried [s]", our_choice=True),
    "sf_t_final": Param(20.0, "float", "horizon of each state-feedback run [s]", our_choice=True),
    "sf_h": Param(
        1e-4, "float", "integration step of the state-feedback runs [s]", our_choice=True
    ),
    "sf_sweep_T_s": Param(
        (1e-2, 3e-3, 1e-3, 3e-4),
        "floats",
        "adaptation periods of the state-feedback L1 sweep [s]",
        our_choice=True,
    ),
    "sf_sweep_K": Param(
        (25.0, 50.0, 100.0, 200.0, 400.0),
        "floats",
        "filter gains K of the state-feedback L1 sweep (D(s) = 1/s)",
        our_choice=True,
    ),
    "sf_sweep_gamma": Param(
        (1e1, 1e2, 1e3, 1e4), "floats", "MRAC adaptation rates Gamma", our_choice=True
    ),
    "sf_tolerance": Param(
        0.05, "float", "criterion tolerance on |y - y_undelayed|", our_choice=True
    ),
    "sf_tau_max": Param(0.4, "float", "largest delay tried [s]", our_choice=True),
    "rel_tol": Param(0.02, "float", "relative width at which the bisection stops", our_choice=True),
    "points": Param(3, "int", "delays per bisection round (one parallel batch)", our_choice=True),
    "record_every": Param(10, "int", "keep every n-th step of the runs", our_choice=True),
}


def _ch2_values(values: dict, **over) -> dict:
    v = {k: p.default for k, p in CH2_PARAMS.items()}
    v.update(amplitude=values["ch2_amplitude"], h=values["ch2_h"])
    v.update(over)
    return v


def ch2_nominal(T_s: float) -> NominalController:
    """The nominal controller of the section-2.4 plant (:mod:`l1coord.l1.baselines`):
    ``A_nom = diag(-1/2, 0)``, ``B_nom = diag(6, 0.3)``, ``d_nom = (0.1, 0)``, ``A_m = -100 I``."""
    return nominal_output_feedback(
        -100 * np.eye(2), np.diag([6.0, 0.3]), A_nom=np.diag([-0.5, 0.0]), d_nom=[0.1, 0.0], T_s=T_s
    )


def _margin(case, values, prefix, **kw) -> dict:
    if prefix == "ch2":
        target = "zero" if values["ch2_amplitude"] == 0.0 else "reference"
    else:
        target = "undelayed"
    crit = DelayCriterion(tolerance=values[f"{prefix}_tolerance"], target=target)
    res = simulated_delay_margin(
        case,
        t_final=values[f"{prefix}_t_final"],
        tau_max=values[f"{prefix}_tau_max"],
        h=values[f"{prefix}_h"],
        criterion=crit,
        rel_tol=values["rel_tol"],
        points=values["points"],
        record_every=values["record_every"],
        **kw,
    )
    return {
        "margin_s": res.margin,
        "upper_s": res.upper if math.isfinite(res.upper) else None,
        "bracketed": res.bracketed,
        "passes_without_delay": res.passes_without_delay,
        "runs": len(res.evaluations),
    }


def _ch2_study(values: dict) -> dict:
    plant, _, ref = build_ch2(_ch2_values(values))
    nom = ch2_nominal(values["ch2_h"])
    x_op = np.zeros(plant.n_states)
    u_op, _ = equilibrium_input(plant, nom, x_op)
    lin = linearize(plant, x_op, u_op, t=values["ch2_t_final"])
    out = {"operating_point": {"x": x_op.tolist(), "u": u_op.tolist()}}
    out["nominal"] = _margin((plant, nom, ref), values, "ch2")
    out["nominal"]["analytic_s"] = loop_margins(lin, controller_state_space(nom)).delay_margin
    sweep_T_s = []
    for T_s in values["ch2_sweep_T_s"]:
        p, c, r = build_ch2(_ch2_values(values, T_s=T_s, k=values["ch2_k"]))
        sweep_T_s.append({"T_s": T_s, **_margin((p, c, r), values, "ch2")})
    c_eq = equivalent_linear(build_ch2(_ch2_values(values, k=values["ch2_k"]))[1])
    out["equivalent_linear_k_held_s"] = loop_margins(lin, c_eq.state_space()).delay_margin
    sweep_k = []
    for k in values["ch2_sweep_k"]:
        p, c, r = build_ch2(_ch2_values(values, T_s=values["ch2_T_s"], k=k))
        row = {"k": k, **_margin((p, c, r), values, "ch2")}
        row["equivalent_linear_s"] = loop_margins(lin, controller_state_space(c)).delay_margin
        sweep_k.append(row)
    out["l1_over_T_s"] = sweep_T_s
    out["l1_over_k"] = sweep_k
    return out


def _sf_values(values: dict) -> dict:
    v = {k: p.default for k, p in SF_PARAMS.items()}
    v.update(h=values["sf_h"], t_final=values["sf_t_final"])
    return v


def _sf_study(values: dict) -> dict:
    v = _sf_values(values)
    parts = build_trackers(v)
    plant, ref = parts["plant"], parts["reference"]
    out = {"nominal": _margin((plant, parts["nominal"], ref), values, "sf")}
    out["l1_over_T_s"] = [
        {"T_s": T_s, **_margin((plant, _l1(v, T_s), ref), values, "sf")}
        for T_s in values["sf_sweep_T_s"]
    ]
    out["l1_over_K"] = [
        {"K": K, **_margin((plant, _l1({**v, "K": K}, v["T_s"]), ref), values, "sf")}
        for K in values["sf_sweep_K"]
    ]
    out["mrac_over_gamma"] = [
        {"Gamma": g, **_margin((plant, _mrac(v, g), ref), values, "sf")}
        for g in values["sf_sweep_gamma"]
    ]
    out["l1_T_s_held"] = v["T_s"]
    return out


def _dataset(spec: ScenarioSpec, seed, metrics: dict):
    import xarray as xr

    ch2, sf = metrics["ch2"], metrics["state_feedback"]

    def col(rows, key="margin_s"):
        return np.array([r[key] for r in rows], dtype=float)

    ds = xr.Dataset(
        {
            "ch2_l1_margin_T_s": (("ch2_T_s",), col(ch2["l1_over_T_s"]), {"units": "s"}),
            "ch2_l1_margin_k": (("ch2_k",), col(ch2["l1_over_k"]), {"units": "s"}),
            "ch2_equivalent_margin_k": (
                ("ch2_k",),
                col(ch2["l1_over_k"], "equivalent_linear_s"),
                {"units": "s"},
            ),
            "sf_l1_margin_T_s": (("sf_T_s",), col(sf["l1_over_T_s"]), {"units": "s"}),
            "sf_l1_margin_K": (("sf_K",), col(sf["l1_over_K"]), {"units": "s"}),
            "sf_mrac_margin_gamma": (("sf_gamma",), col(sf["mrac_over_gamma"]), {"units": "s"}),
        },
        coords={
            "ch2_T_s": [r["T_s"] for r in ch2["l1_over_T_s"]],
            "ch2_k": [r["k"] for r in ch2["l1_over_k"]],
            "sf_T_s": [r["T_s"] for r in sf["l1_over_T_s"]],
            "sf_K": [r["K"] for r in sf["l1_over_K"]],
            "sf_gamma": [r["Gamma"] for r in sf["mrac_over_gamma"]],
        },
    )
    ds.attrs = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "parameters": json.dumps(spec.describe()["parameters"]),
        "ch2_nominal_margin_s": ch2["nominal"]["margin_s"],
        "ch2_nominal_analytic_s": ch2["nominal"]["analytic_s"],
        "ch2_equivalent_k_held_s": ch2["equivalent_linear_k_held_s"],
        "ch2_k_held": spec["ch2_k"],
        "ch2_T_s_held": spec["ch2_T_s"],
        "sf_nominal_margin_s": sf["nominal"]["margin_s"],
        "sf_T_s_held": sf["l1_T_s_held"],
    }
    return ds


def _trend(xs, ys) -> str:
    """'rises', 'falls' or 'is not monotone' as x grows."""
    order = np.argsort(xs)
    y = np.asarray(ys, dtype=float)[order]
    d = np.diff(y)
    if np.all(d >= 0) and np.any(d > 0):
        return "rises"
    if np.all(d <= 0) and np.any(d < 0):
        return "falls"
    return "is not monotone" if np.any(d != 0) else "is constant"


def run_delay_margin(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``l1-delay-margin`` (deterministic; ``seed`` is recorded only)."""
    import time

    values = spec.sampled_values(seed)
    t0 = time.perf_counter()
    metrics = {"ch2": _ch2_study(values), "state_feedback": _sf_study(values)}
    ch2, sf = metrics["ch2"], metrics["state_feedback"]
    metrics["trends"] = {
        "ch2 L1 margin as T_s shrinks": _trend(
            [-r["T_s"] for r in ch2["l1_over_T_s"]], [r["margin_s"] for r in ch2["l1_over_T_s"]]
        ),
        "ch2 L1 margin as k grows": _trend(
            [r["k"] for r in ch2["l1_over_k"]], [r["margin_s"] for r in ch2["l1_over_k"]]
        ),
        "state-feedback L1 margin as T_s shrinks": _trend(
            [-r["T_s"] for r in sf["l1_over_T_s"]], [r["margin_s"] for r in sf["l1_over_T_s"]]
        ),
        "state-feedback L1 margin as K grows": _trend(
            [r["K"] for r in sf["l1_over_K"]], [r["margin_s"] for r in sf["l1_over_K"]]
        ),
        "MRAC margin as Gamma grows": _trend(
            [r["Gamma"] for r in sf["mrac_over_gamma"]],
            [r["margin_s"] for r in sf["mrac_over_gamma"]],
        ),
    }
    metrics["criterion"] = {
        "rule": "stability",
        "target": {
            "ch2": "zero" if values["ch2_amplitude"] == 0.0 else "reference",
            "state_feedback": "undelayed",
        },
        "window": "last quarter of the horizon",
        "ch2_tolerance": values["ch2_tolerance"],
        "sf_tolerance": values["sf_tolerance"],
    }
    rows = [
        ch2["nominal"],
        *ch2["l1_over_T_s"],
        *ch2["l1_over_k"],
        sf["nominal"],
        *sf["l1_over_T_s"],
        *sf["l1_over_K"],
        *sf["mrac_over_gamma"],
    ]
    ok = all(r["passes_without_delay"] for r in rows)
    msg = "" if ok else "a design fails the criterion without delay"
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=_dataset(spec, seed, metrics),
        metrics=metrics,
        status="success" if ok else "failed",
        message=msg,
        timing={"simulate_s": time.perf_counter() - t0},
    )


def checks_delay_margin(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties: margins found, and the two cross-checks of the analysis."""
    m = outcome.metrics
    if outcome.status != "success" or not m:
        return [("every design passes without delay", outcome.message, False)]
    ch2, sf = m["ch2"], m["state_feedback"]
    rows = [
        ch2["nominal"],
        *ch2["l1_over_T_s"],
        *ch2["l1_over_k"],
        sf["nominal"],
        *sf["l1_over_T_s"],
        *sf["l1_over_K"],
        *sf["mrac_over_gamma"],
    ]
    n_br = sum(r["bracketed"] for r in rows)
    nom, ana = ch2["nominal"]["margin_s"], ch2["nominal"]["analytic_s"]
    fastest = min(ch2["l1_over_T_s"], key=lambda r: r["T_s"])
    eq = ch2["equivalent_linear_k_held_s"]
    return [
        ("every margin is bracketed below tau_max", f"{n_br} of {len(rows)}", n_br == len(rows)),
        (
            "ch2 nominal: simulated margin within 10 % of the analytic margin of its linearisation",
            f"{nom * 1e3:.3f} ms vs {ana * 1e3:.3f} ms",
            abs(nom / ana - 1) < 0.10,
        ),
        (
            "ch2 L1 at the smallest T_s within 10 % of its T_s -> 0 linear controller's "
            "analytic margin",
            f"{fastest['margin_s'] * 1e3:.3f} ms vs {eq * 1e3:.3f} ms",
            abs(fastest["margin_s"] / eq - 1) < 0.10,
        ),
    ]


def _plot(outcome: ScenarioOutcome, figures_dir):
    return plot_delay_margin(outcome.dataset, figures_dir)


L1_DELAY_MARGIN = ScenarioSpec(
    id="l1-delay-margin",
    title="Time-delay margin against adaptation speed: L1, nominal control and MRAC",
    chapter="1 (the robustness claim), 2.4 and the state-feedback toolbox",
    figures=("delay margin against T_s, k and Gamma",),
    equations=("tau_m = PM / omega_c", "2.3.2", "2.3.3", "2.3.4"),
    reproduces="the time-delay margin of L1 as adaptation speeds up (T_s down, filter "
    "bandwidth up) and of MRAC as Gamma grows, against the nominal controller's, "
    "on the chapter-2 plant and the state-feedback example",
    params=PARAMS,
    runner=run_delay_margin,
    plotter=_plot,
    outputs=("result.nc", "metrics.json", "figures/fig_delay_margin.png"),
    checks=checks_delay_margin,
    notes=(
        "Criterion (our choice): bounded, and over the last quarter of the horizon the "
        "error (|y| for the chapter-2 regulation, |y - y_undelayed| for the "
        "state-feedback example) within the tolerance or still decaying; margins by scan "
        "and bisection to the relative width rel_tol (l1coord.analysis).",
        "The chapter-2 runs regulate at the operating point (x = 0, u = (-1/60, 0)); "
        "the analytic margins are those of the loop linearised there and broken at the "
        "plant input.",
        "MRAC is not defined for the non-affine chapter-2 plant; its panel says so.",
        "The metrics' 'trends' state in which direction each margin moves as adaptation "
        "speeds up, as measured.",
    ),
    quick={
        "ch2_t_final": 3.0,
        "ch2_sweep_T_s": (1e-3, 1e-5),
        "ch2_sweep_k": (40.0, 80.0),
        "sf_t_final": 10.0,
        "sf_sweep_T_s": (1e-2, 1e-3),
        "sf_sweep_K": (50.0, 200.0),
        "sf_sweep_gamma": (1e2, 1e4),
        "rel_tol": 0.05,
        "record_every": 20,
    },
)
