"""Scenario ``l1-state-feedback``: state-feedback L1 against a nominal controller and MRAC.

A second-order plant (our choice, not from the dissertation; every value documented as
``our_choice``) with unknown time-varying parameters, a matched nonlinearity and an
unmatched disturbance:

.. math::

    \\dot x_1 &= x_2 + d\\,\\sin(w_d t) + c_{um} \\tanh(x_1), \\\\
    \\dot x_2 &= -a_1(t) x_1 - a_2(t) x_2 + \\omega(t) u + c_s \\sin(x_1) + c_q x_2 |x_2|,

``a_1(t) = a1 + da1 sin(wa1 t)``, ``a_2(t) = a2 + da2 cos(wa2 t)``,
``omega(t) = omega + domega sin(womega t)``; performance output ``y = x_1`` tracks
``r = sin(t)`` through the desired system ``x_des' = A_m x_des + B_m K_g r`` with
``A_m = [[0, 1], [-25, -10]]``, ``B_m = [0, 1]^T``, ``C = [1, 0]``.  In the form of
:class:`l1coord.l1.L1StateFeedback`, ``B_um`` spans ``e_1`` (the null space of
``B_m^T``), so the ``x_1`` terms are unmatched.

Trackers (all designed for the same ``A_m`` and desired system):

* ``l1``: :class:`~l1coord.l1.L1StateFeedback`, ``D(s) = 1/s``, ``K = 100``,
  ``omega in [0.5, 2]``, ``omega_0 = 1``, unmatched compensation ``"dynamic"``;
* ``nominal``: :func:`~l1coord.l1.baselines.nominal_state_feedback` on the stated nominal
  model ``x' = [[0, 1], [-nom_a1, -nom_a2]] x + B_m omega_0 u``;
* ``mrac``: :class:`~l1coord.l1.baselines.MRACController` with regressor
  ``phi = [x1, x2, sin x1, x2 |x2|, 1]`` (the matched part is in its class, the
  unmatched part and the time variation are not), ``Gamma = Gamma_r = gamma``.

An internal sweep runs L1 at three adaptation periods ``sweep_T_s`` and MRAC at three
rates ``sweep_gamma`` and reports tracking error, peak control and the high-frequency
content of ``u`` (:func:`l1coord.metrics.high_frequency_content`, cutoff ``hf_cutoff``).
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..l1.baselines import MRACController, nominal_state_feedback
from ..l1.state_feedback import L1StateFeedback
from ..metrics import control_effort, high_frequency_content, max_abs_error, peak_abs
from ..models import Plant
from ..plotting.l1_state_feedback import plot_l1_state_feedback
from ..references import Sinusoid
from ..sim import simulate
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

__all__ = ["L1_STATE_FEEDBACK", "build_trackers", "sf_plant_f", "sf_regressor", "TRACKERS"]

TRACKERS = ("l1", "nominal", "mrac")
A_M = np.array([[0.0, 1.0], [-25.0, -10.0]])
B_M = np.array([[0.0], [1.0]])
C_OUT = np.array([[1.0, 0.0]])


def sf_plant_f(t, x, u, p, dx):
    """The scenario's plant (module docstring); ``p`` = (a1, da1, wa1, a2, da2, wa2,
    omega, domega, womega, c_s, c_q, d, w_d, c_um)."""
    a1 = p[0] + p[1] * math.sin(p[2] * t)
    a2 = p[3] + p[4] * math.cos(p[5] * t)
    w = p[6] + p[7] * math.sin(p[8] * t)
    g = p[9] * math.sin(x[0]) + p[10] * x[1] * abs(x[1])
    dx[0] = x[1] + p[11] * math.sin(p[12] * t) + p[13] * math.tanh(x[0])
    dx[1] = -a1 * x[0] - a2 * x[1] + w * u[0] + g


def sf_regressor(t, x, p, out):
    """MRAC regressor ``phi(x) = [x1, x2, sin x1, x2 |x2|, 1]``."""
    out[0] = x[0]
    out[1] = x[1]
    out[2] = math.sin(x[0])
    out[3] = x[1] * abs(x[1])
    out[4] = 1.0


PLANT_KEYS = (
    "a1",
    "da1",
    "wa1",
    "a2",
    "da2",
    "wa2",
    "omega",
    "domega",
    "womega",
    "c_s",
    "c_q",
    "d",
    "w_d",
    "c_um",
)

PARAMS = {
    "t_final": Param(20.0, "float", "horizon [s]", our_choice=True),
    "h": Param(
        1e-4, "float", "integration step [s] (RK4); every T_s must be a multiple", our_choice=True
    ),
    "record_every": Param(10, "int", "keep every n-th step", our_choice=True),
    "transient": Param(
        5.0, "float", "metrics 'after the transient' start here [s]", our_choice=True
    ),
    "T_s": Param(1e-3, "float", "L1 adaptation period [s]", our_choice=True),
    "K": Param(100.0, "float", "L1 filter gain K (D(s) = 1/s)", our_choice=True),
    "omega_0": Param(
        1.0, "float", "nominal input gain (L1 predictor and nominal design)", our_choice=True
    ),
    "omega_lo": Param(0.5, "float", "known lower bound of the input gain", our_choice=True),
    "omega_hi": Param(2.0, "float", "known upper bound of the input gain", our_choice=True),
    "unmatched": Param(
        "dynamic",
        "str",
        "L1 unmatched compensation",
        choices=("dynamic", "dc", "none"),
        our_choice=True,
    ),
    "gamma": Param(100.0, "float", "MRAC adaptation rate Gamma = Gamma_r", our_choice=True),
    "sweep_T_s": Param(
        (1e-2, 3e-3, 1e-3), "floats", "L1 adaptation periods of the sweep [s]", our_choice=True
    ),
    "sweep_gamma": Param(
        (1e2, 1e3, 1e4), "floats", "MRAC adaptation rates of the sweep", our_choice=True
    ),
    "hf_cutoff": Param(
        20.0, "float", "cutoff of the high-frequency content of u [rad/s]", our_choice=True
    ),
    "amplitude": Param(1.0, "float", "reference amplitude", our_choice=True),
    "frequency": Param(1.0, "float", "reference frequency [rad/s]", our_choice=True),
    "nom_a1": Param(1.0, "float", "nominal model: a1", our_choice=True),
    "nom_a2": Param(-0.5, "float", "nominal model: a2", our_choice=True),
    "a1": Param(1.0, "float", "plant: mean stiffness a1", our_choice=True),
    "da1": Param(0.5, "float", "plant: amplitude of the variation of a1", our_choice=True),
    "wa1": Param(0.6, "float", "plant: frequency of the variation of a1 [rad/s]", our_choice=True),
    "a2": Param(
        -0.5, "float", "plant: mean damping a2 (negative: open-loop unstable)", our_choice=True
    ),
    "da2": Param(0.3, "float", "plant: amplitude of the variation of a2", our_choice=True),
    "wa2": Param(0.4, "float", "plant: frequency of the variation of a2 [rad/s]", our_choice=True),
    "omega": Param(1.2, "float", "plant: mean input gain", our_choice=True),
    "domega": Param(0.2, "float", "plant: amplitude of the input-gain variation", our_choice=True),
    "womega": Param(
        0.3, "float", "plant: frequency of the input-gain variation [rad/s]", our_choice=True
    ),
    "c_s": Param(1.0, "float", "plant: matched nonlinearity c_s sin(x1)", our_choice=True),
    "c_q": Param(0.3, "float", "plant: matched nonlinearity c_q x2 |x2|", our_choice=True),
    "d": Param(0.3, "float", "plant: unmatched disturbance amplitude", our_choice=True),
    "w_d": Param(0.5, "float", "plant: unmatched disturbance frequency [rad/s]", our_choice=True),
    "c_um": Param(0.2, "float", "plant: unmatched nonlinearity c_um tanh(x1)", our_choice=True),
}

UNCERTAIN = (
    UncertainParameter("a1", "uniform", 0.5, 1.5, "our choice"),
    UncertainParameter("a2", "uniform", -1.0, 0.0, "our choice"),
    UncertainParameter(
        "omega", "uniform", 0.8, 1.6, "our choice; with domega inside [omega_lo, omega_hi]"
    ),
    UncertainParameter("c_s", "uniform", 0.5, 1.5, "our choice"),
    UncertainParameter("d", "uniform", 0.0, 0.5, "our choice"),
)


def _plant(values: dict) -> Plant:
    return Plant(
        f=sf_plant_f,
        n_states=2,
        n_inputs=1,
        output=(0, 1),
        params=[values[k] for k in PLANT_KEYS],
        x0=[0.0, 0.0],
        name="l1-state-feedback plant",
    )


def _l1(values: dict, T_s: float) -> L1StateFeedback:
    return L1StateFeedback(
        A_m=A_M,
        B_m=B_M,
        C=C_OUT,
        K=values["K"],
        T_s=T_s,
        omega_0=values["omega_0"],
        omega_range=(values["omega_lo"], values["omega_hi"]),
        unmatched=values["unmatched"],
    )


def _mrac(values: dict, gamma: float) -> MRACController:
    return MRACController(
        A_m=A_M, B=B_M, C=C_OUT, phi=sf_regressor, n_phi=5, Gamma=gamma, T_s=values["h"]
    )


def build_trackers(values: dict) -> dict:
    """Plant, reference and the three controllers from parameter values."""
    A_nom = np.array([[0.0, 1.0], [-values["nom_a1"], -values["nom_a2"]]])
    return {
        "plant": _plant(values),
        "reference": Sinusoid(size=1, amplitude=values["amplitude"], frequency=values["frequency"]),
        "l1": _l1(values, values["T_s"]),
        "nominal": nominal_state_feedback(
            A_M, B_M, C_OUT, omega_0=values["omega_0"], A_nom=A_nom, T_s=values["h"]
        ),
        "mrac": _mrac(values, values["gamma"]),
    }


def _run(parts, ctrl, values):
    return simulate(
        parts["plant"],
        ctrl,
        parts["reference"],
        t_final=values["t_final"],
        h=values["h"],
        record_every=values["record_every"],
        throw=False,
    )


def _summary(res, values, n_rec) -> dict:
    t = res.time
    after = values["transient"]
    if res.status.value != "success" or t.size < 4 or t[-1] <= after:
        return {"status": res.status.value, "message": res.message}
    y = res["x"][:, :1]
    return {
        "status": "success",
        "max_abs_y_minus_y_des_after_transient": float(
            max_abs_error(t, y, res["y_des"], after=after)[0]
        ),
        "max_abs_y_minus_r_after_transient": float(max_abs_error(t, y, res["r"], after=after)[0]),
        "peak_abs_u": float(peak_abs(t, res["u"])[0]),
        "control_effort": float(control_effort(t, res["u"])[0]),
        "high_frequency_content_u": float(
            high_frequency_content(t[t >= after], res["u"][t >= after], cutoff=values["hf_cutoff"])[
                0
            ]
        ),
    }


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    if a.shape[0] == n:
        return a
    out = np.full((n,) + a.shape[1:], np.nan)
    out[: a.shape[0]] = a
    return out


def run_l1_state_feedback(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``l1-state-feedback``: a pure function of ``(spec, seed)``."""
    import xarray as xr

    values = spec.sampled_values(seed)
    parts = build_trackers(values)
    n_rec = int(round(values["t_final"] / values["h"])) // values["record_every"] + 1
    results = {name: _run(parts, parts[name], values) for name in TRACKERS}
    sweep_l1 = [_run(parts, _l1(values, T_s), values) for T_s in values["sweep_T_s"]]
    sweep_mr = [_run(parts, _mrac(values, g), values) for g in values["sweep_gamma"]]
    ok = all(r.status.value == "success" for r in results.values())
    t = np.arange(n_rec) * values["h"] * values["record_every"]

    def stack(name):
        return np.stack([_pad(results[k][name], n_rec) for k in TRACKERS])

    ds = xr.Dataset(
        {
            "x": (("tracker", "time", "state"), stack("x"), {"units": "1"}),
            "u": (("tracker", "time", "input"), stack("u"), {"units": "1"}),
            "x_des": (("tracker", "time", "state"), stack("x_des"), {"units": "1"}),
            "y_des": (("tracker", "time", "reference"), stack("y_des"), {"units": "1"}),
            "r": (("time", "reference"), _pad(results["l1"]["r"], n_rec), {"units": "1"}),
            "l1_sigma1_hat": (("time", "input"), _pad(results["l1"]["sigma1_hat"], n_rec)),
            "l1_sigma2_hat": (("time", "unmatched"), _pad(results["l1"]["sigma2_hat"], n_rec)),
            "mrac_theta_hat": (("time", "regressor"), _pad(results["mrac"]["theta_hat"], n_rec)),
            "sweep_l1_error": (
                ("sweep_T_s", "time"),
                np.stack([_pad(r["x"][:, 0] - r["y_des"][:, 0], n_rec) for r in sweep_l1]),
            ),
            "sweep_l1_u": (
                ("sweep_T_s", "time"),
                np.stack([_pad(r["u"][:, 0], n_rec) for r in sweep_l1]),
            ),
            "sweep_mrac_error": (
                ("sweep_gamma", "time"),
                np.stack([_pad(r["x"][:, 0] - r["y_des"][:, 0], n_rec) for r in sweep_mr]),
            ),
            "sweep_mrac_u": (
                ("sweep_gamma", "time"),
                np.stack([_pad(r["u"][:, 0], n_rec) for r in sweep_mr]),
            ),
        },
        coords={
            "tracker": list(TRACKERS),
            "time": ("time", t, {"units": "s"}),
            "sweep_T_s": list(values["sweep_T_s"]),
            "sweep_gamma": list(values["sweep_gamma"]),
        },
    )
    msgs = "; ".join(f"{k}: {r.message}" for k, r in results.items() if r.message)
    ds.attrs = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "parameters": json.dumps(spec.describe()["parameters"]),
        "status": "success" if ok else "diverged",
        "message": msgs,
    }
    metrics = {k: _summary(results[k], values, n_rec) for k in TRACKERS}
    metrics["adaptation_sweep"] = {
        "l1": [
            dict(T_s=T_s, **_summary(r, values, n_rec))
            for T_s, r in zip(values["sweep_T_s"], sweep_l1)
        ],
        "mrac": [
            dict(Gamma=g, **_summary(r, values, n_rec))
            for g, r in zip(values["sweep_gamma"], sweep_mr)
        ],
    }
    metrics["hf_cutoff_rad_s"] = values["hf_cutoff"]
    metrics["transient_s"] = values["transient"]
    metrics["sampled_parameters"] = {u.name: values[u.name] for u in spec.uncertain}
    timing = {
        "compile_s": sum(r.attrs["timing"]["compile_s"] for r in results.values()),
        "simulate_s": sum(
            r.attrs["timing"]["simulate_s"] for r in [*results.values(), *sweep_l1, *sweep_mr]
        ),
    }
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status="success" if ok else "diverged",
        message=msgs,
        timing=timing,
    )


#: Thresholds of :func:`checks_l1_state_feedback` (our choice, stated).
L1_ERROR_MAX = 0.02
L1_HF_MAX = 0.05


def checks_l1_state_feedback(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties: L1's central claim against both baselines."""
    m = outcome.metrics
    if outcome.status != "success" or not m:
        return [("all three trackers complete", outcome.status, False)]
    key = "max_abs_y_minus_y_des_after_transient"
    sw_l1, sw_mr = m["adaptation_sweep"]["l1"], m["adaptation_sweep"]["mrac"]
    ok_sweeps = all(s["status"] == "success" for s in sw_l1 + sw_mr)
    if not ok_sweeps:
        return [("every sweep run completes", str([s["status"] for s in sw_l1 + sw_mr]), False)]
    l1_err = [s[key] for s in sw_l1]
    l1_hf = [s["high_frequency_content_u"] for s in sw_l1]
    mr_hf = [s["high_frequency_content_u"] for s in sw_mr]
    order = np.argsort(outcome.spec["sweep_T_s"])[::-1]  # decreasing T_s
    l1_sorted = [l1_err[i] for i in order]
    gorder = np.argsort(outcome.spec["sweep_gamma"])
    mr_sorted = [mr_hf[i] for i in gorder]
    return [
        (
            f"L1 tracks the desired system: max |y - y_des| after the transient < {L1_ERROR_MAX}",
            f"{m['l1'][key]:.4g}",
            m["l1"][key] < L1_ERROR_MAX,
        ),
        (
            "L1 tracks better than the nominal controller and MRAC",
            f"l1 {m['l1'][key]:.3g}, nominal {m['nominal'][key]:.3g}, mrac {m['mrac'][key]:.3g}",
            m["l1"][key] < min(m["nominal"][key], m["mrac"][key]),
        ),
        (
            "L1 error decreases monotonically as T_s decreases",
            ", ".join(f"{v:.3g}" for v in l1_sorted),
            all(b < a for a, b in zip(l1_sorted, l1_sorted[1:])),
        ),
        (
            f"L1 control stays smooth: high-frequency content < {L1_HF_MAX} at every T_s",
            ", ".join(f"{v:.3g}" for v in l1_hf),
            max(l1_hf) < L1_HF_MAX,
        ),
        (
            "MRAC high-frequency content grows with Gamma and exceeds L1's at the largest",
            ", ".join(f"{v:.3g}" for v in mr_sorted),
            all(b > a for a, b in zip(mr_sorted, mr_sorted[1:])) and mr_sorted[-1] > max(l1_hf),
        ),
    ]


def _plot(outcome: ScenarioOutcome, figures_dir):
    return plot_l1_state_feedback(outcome.dataset, figures_dir)


L1_STATE_FEEDBACK = ScenarioSpec(
    id="l1-state-feedback",
    title="State-feedback L1 with unmatched uncertainty against nominal control and MRAC",
    chapter="toolbox (Xargay, Hovakimyan and Cao, ACC 2010)",
    figures=("outputs", "controls", "adaptation sweep"),
    equations=(
        "predictor xhat' = A_m xhat + B_m (omega_0 u + sigma1) + B_um sigma2",
        "[sigma1; sigma2] = -B^-1 Phi(T_s)^-1 e^(A_m T_s) xtilde(i T_s)",
        "u = -K D(s) (omega_0 u + sigma1 + H_m^-1 H_um sigma2 - K_g r)",
    ),
    reproduces="L1's tracking improves as T_s shrinks while its control stays smooth; MRAC's "
    "control gains high-frequency content as Gamma grows; the nominal controller "
    "has no means to reject the uncertainty",
    params=PARAMS,
    runner=run_l1_state_feedback,
    plotter=_plot,
    outputs=(
        "result.nc",
        "metrics.json",
        "figures/fig_outputs.png",
        "figures/fig_controls.png",
        "figures/fig_adaptation_sweep.png",
    ),
    uncertain=UNCERTAIN,
    checks=checks_l1_state_feedback,
    notes=(
        "The plant, the trackers' tuning and every threshold are our choice (the "
        "literature gives the controllers, not these values).",
        "MRAC is given the matched part's exact regressor; the unmatched x1 terms and the "
        "time variation of the parameters are outside its class, as they are outside "
        "the nominal model. MRAC starts from a zero estimate, as L1 does (both adapt "
        "everything but A_m); the nominal controller uses the stated nominal model.",
        "The quick variant keeps the 20 s horizon (only the recording is coarser): the "
        "growth of MRAC's high-frequency content with Gamma appears after about 10 s.",
    ),
    # The horizon is not shortened: MRAC's high-frequency oscillation under the unmatched
    # disturbance (parameter drift) develops after about 10 s; a run takes under 1 s.
    quick={"record_every": 20},
)
