"""Scenario ``ch2-mimo``: section 2.4 of the dissertation.

The non-affine MIMO plant of section 2.4 under the chapter-2 L1 adaptive
output-feedback controller: ``W = -I``, ``k = 80``, ``A_m = -100 I``,
``B_m = diag(1, 5)``, ``T_s = 1e-5``, 10 s, sinusoidal references of amplitude
1 and frequency 1 rad/s on both channels (figures 2.4.1-2.4.3).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ValidationError, describe
from ..l1 import L1OutputFeedback
from ..metrics import control_effort, max_abs_error, peak_abs, signal_range
from ..models import Ch2MimoPlant
from ..plotting.ch2 import plot_ch2
from ..references import Sinusoid
from ..sim import simulate, simulate_batch
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["CH2_MIMO", "build_ch2"]

K_G_NOTE = (
    "Feed-forward gain: section 2.4 prints k_g = -B_m^-1 A_m. With u = u_ad + B_m^-1 k_g r "
    "that gives y_2 -> r/5 for B_m = diag(1, 5), while figure 2.4.1 shows y_2 tracking r. "
    "The reading that reproduces the figure is k_g = -A_m in (2.2.5) (the conventional "
    "choice named below (2.2.5)); it is the default (k_g='minus_A_m'). k_g='printed' runs "
    "the printed formula."
)
SIGN_NOTE = (
    "Assumption 2.2.1 prints '(df/du) B_m^-1 W positive definite'; in the chapter's own "
    "example it is negative definite (W = -I). The printed (2.3.35), u_ref' = B_m^-1 k_g r' "
    "- k B_m^-1 W psi_ref, is consistent with that assumption, but it inherits a sign slip "
    "of (2.3.30): differentiating (2.3.7), u_ref = B_m^-1 k_g r - B_m^-1 C(s) sigma_ref, "
    "gives u_ref' = B_m^-1 k_g r' - B_m^-1 nu_ref' (printed: + B_m^-1 nu_ref'), hence "
    "u_ref' = B_m^-1 k_g r' + k B_m^-1 W psi_ref with (2.3.34). (2.3.81) carries this "
    "correct sign. The condition the analysis needs is therefore -(df/du) B_m^-1 W "
    "positive definite, in the sense of its symmetric part; the example meets it, but only "
    "on an operating region: df1/du1 = 5 + cos(x1 u1) - x1 u1 sin(x1 u1) changes sign near "
    "|x1 u1| = 7.2. l1coord.l1.design.check_input_condition checks it on a box of states "
    "and inputs."
)
REFERENCE_NOTE = (
    "The text speaks of 'a large initial tracking error' although sin starts at 0 with "
    "x(0) = 0; reference='cosine' starts the reference at 1 and shows that transient."
)

FIG_243_NOTE = (
    "Figure 2.4.3 (controls) has the axis -10...25. No printed setting of section 2.4 "
    "reproduces it: with x(0) = 0 and sin references u stays within [-3.3, 5.3] "
    "(k_g = -A_m) or [-0.7, 0.7] (the printed k_g = -B_m^-1 A_m); cosine references "
    "make u1 jump to B_m^-1 k_g r(0) = 100 at t = 0. What comes close is a nonzero "
    "initial output, which the printed x(0) = 0 excludes: y0 = (-1.5, 0.2) gives u in "
    "[-9.5, 22.6], an axis of -10...25, and the 'large initial tracking error' the text "
    "mentions, while x3, x4 stay within +-1.5 and the tracking after 2 s is unchanged."
)

PARAMS = {
    "t_final": Param(10.0, "float", "horizon [s]"),
    "T_s": Param(1e-5, "float", "adaptation period of the piecewise-constant law (2.3.2) [s]"),
    "h": Param(None, "float", "integration step [s]; T_s by default (T_s must be a multiple)"),
    "k": Param(80.0, "float", "filter gain k of C(s) = -(sI - kW)^-1 kW"),
    "w": Param(-1.0, "float", "W = w I (Hurwitz: w < 0)"),
    "a_m": Param(-100.0, "float", "A_m = a_m I (Hurwitz: a_m < 0)"),
    "b_m": Param((1.0, 5.0), "floats", "B_m = diag(b_m)"),
    "k_g": Param(
        "minus_A_m",
        "str",
        "feed-forward gain reading: 'minus_A_m' (k_g = -A_m) or "
        "'printed' (k_g = -B_m^-1 A_m as printed in section 2.4)",
        choices=("minus_A_m", "printed"),
    ),
    "reference": Param(
        "sine", "str", "reference waveform on both channels", choices=("sine", "cosine")
    ),
    "y0": Param(
        (0.0, 0.0),
        "floats",
        "initial output (x1(0), x2(0)); section 2.4 prints x(0) = 0 (x3(0) = x4(0) = 0 always)",
    ),
    "amplitude": Param(1.0, "float", "reference amplitude"),
    "frequency": Param(1.0, "float", "reference frequency [rad/s]"),
    "method": Param("rk4", "str", "plant integrator", choices=("rk4", "euler")),
    "record_every": Param(10, "int", "keep every n-th step", our_choice=True),
    "transient": Param(
        2.0, "float", "metrics 'after' the transient start here [s]", our_choice=True
    ),
    "c1": Param(5.0, "float", "plant: input-gain coefficient of u1 in x1'"),
    "c2": Param(0.1, "float", "plant: constant disturbance in x1'"),
    "c3": Param(0.3, "float", "plant: input gain of u2 in x2'"),
    "c4": Param(0.5, "float", "plant: input gain of u2 in x4'"),
}

UNCERTAIN = (
    UncertainParameter("c1", "uniform", 4.0, 6.0, "our choice: +-20 %"),
    UncertainParameter("c2", "uniform", 0.0, 0.2, "our choice"),
    UncertainParameter("c3", "uniform", 0.2, 0.4, "our choice"),
    UncertainParameter("c4", "uniform", 0.3, 0.7, "our choice"),
)


def build_ch2(values: dict) -> tuple[Ch2MimoPlant, L1OutputFeedback, Sinusoid]:
    """Plant, controller and reference of ``ch2-mimo`` from parameter values."""
    m = 2
    A_m = values["a_m"] * np.eye(m)
    b_m = np.asarray(values["b_m"], dtype=float)
    B_m = np.diag(b_m) if b_m.size == m else b_m  # a wrong size is refused by the controller
    if values["k_g"] == "minus_A_m":
        k_g = -A_m
    else:
        k_g = -np.linalg.solve(B_m, A_m) if B_m.ndim == 2 and B_m.shape == (m, m) else None
    ctrl = L1OutputFeedback(
        A_m=A_m, B_m=B_m, W=values["w"] * np.eye(m), k=values["k"], T_s=values["T_s"], k_g=k_g
    )
    y0 = np.asarray(values["y0"], dtype=float)
    if y0.shape != (m,):
        raise ValidationError(describe("y0", f"{m} values (x1(0), x2(0))", values["y0"]))
    plant = Ch2MimoPlant(
        c1=values["c1"],
        c2=values["c2"],
        c3=values["c3"],
        c4=values["c4"],
        x0=np.concatenate([y0, np.zeros(2)]),
    )
    ref = Sinusoid(
        size=m,
        amplitude=values["amplitude"],
        frequency=values["frequency"],
        kind=values["reference"],
    )
    return plant, ctrl, ref


def metrics_ch2(t: np.ndarray, ds: xr.Dataset, transient: float) -> dict:
    """Scalar summaries of figures 2.4.1-2.4.3."""
    y, r, yd, u, x = (ds[v].values for v in ("y", "r", "y_des", "u", "x"))
    after = transient if t[-1] > transient else None
    lo_u, hi_u = signal_range(t, u)
    lo_x, hi_x = signal_range(t, x)
    period = 2 * np.pi / max(1e-12, float(np.max(np.abs(ds.attrs.get("frequency", 1.0)))))
    last = t >= t[-1] - period
    amp = 0.5 * (y[last].max(axis=0) - y[last].min(axis=0))
    return {
        "max_abs_y_minus_r_after_transient": max_abs_error(t, y, r, after=after).tolist(),
        "max_abs_y_minus_y_des_after_transient": max_abs_error(t, y, yd, after=after).tolist(),
        "max_abs_y_minus_y_des": max_abs_error(t, y, yd).tolist(),
        "x3_range": [float(lo_x[2]), float(hi_x[2])],
        "x4_range": [float(lo_x[3]), float(hi_x[3])],
        "u_range": [float(lo_u.min()), float(hi_u.max())],
        "peak_abs_u": peak_abs(t, u).tolist(),
        "control_effort": control_effort(t, u).tolist(),
        "output_amplitude_last_period": amp.tolist(),
        "transient_s": transient if after is not None else 0.0,
    }


def _outcome(spec: ScenarioSpec, seed: int | None, values: dict, res) -> ScenarioOutcome:
    full = res.to_xarray()
    ds = full[["y", "r", "y_des", "u", "x", "sigma_hat", "yhat"]]
    ds.attrs = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "parameters": json.dumps(spec.describe()["parameters"]),
        "status": res.status.value,
        "message": res.message,
        "frequency": values["frequency"],
    }
    metrics = metrics_ch2(res.time, ds, values["transient"]) if res.time.size >= 2 else {}
    metrics["sampled_parameters"] = {u.name: values[u.name] for u in spec.uncertain}
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=res.status.value,
        message=res.message,
        timing=res.attrs["timing"],
    )


def run_ch2(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch2-mimo``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    plant, ctrl, ref = build_ch2(values)
    res = simulate(
        plant,
        ctrl,
        ref,
        t_final=values["t_final"],
        h=values["h"],
        method=values["method"],
        record_every=values["record_every"],
        throw=False,
        progress=progress,
    )
    return _outcome(spec, seed, values, res)


def run_ch2_batch(
    spec: ScenarioSpec,
    seeds: Sequence[int | None],
    *,
    threads: int | None = None,
    specs: Sequence[ScenarioSpec] | None = None,
) -> list[ScenarioOutcome]:
    """Runs of one spec for several seeds in one parallel compiled loop.

    Equal, run by run, to :func:`run_ch2` for each seed.

    Parameters
    ----------
    spec : ScenarioSpec
        The spec of every run (unless ``specs`` is given).
    seeds : sequence of int or None
    threads : int, optional
        Numba threads of the batch loop.
    specs : sequence of ScenarioSpec, optional
        One spec per seed (e.g. grid points of a sweep).  Runs that share the
        loop settings (``t_final``, ``h``, ``T_s``, ``method``, ``record_every``)
        run together in one compiled loop; parameters such as ``k``, ``a_m``,
        ``b_m`` or the plant coefficients may differ within a batch.
    """
    seeds = list(seeds)
    specs = [spec] * len(seeds) if specs is None else list(specs)
    if len(specs) != len(seeds):
        raise ValidationError(describe("specs", f"one spec per seed ({len(seeds)})", len(specs)))
    values = [s.sampled_values(seed) for s, seed in zip(specs, seeds)]
    groups: dict[tuple, list[int]] = {}
    for i, v in enumerate(values):
        key = (v["t_final"], v["h"], v["T_s"], v["method"], v["record_every"])
        groups.setdefault(key, []).append(i)
    out: list[ScenarioOutcome | None] = [None] * len(seeds)
    for idx in groups.values():
        v0 = values[idx[0]]
        cases = [build_ch2(values[i]) for i in idx]
        results = simulate_batch(
            cases,
            t_final=v0["t_final"],
            h=v0["h"],
            method=v0["method"],
            record_every=v0["record_every"],
            threads=threads,
        )
        for i, res in zip(idx, results):
            out[i] = _outcome(specs[i], seeds[i], values[i], res)
    return out


def checks_ch2(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties of the default run (section 2.4's figures)."""
    m = outcome.metrics
    if not m or outcome.status != "success":
        return [("run completes", outcome.status, False)]
    err = max(m["max_abs_y_minus_r_after_transient"])
    xr = m["x3_range"] + m["x4_range"]
    ur = m["u_range"]
    amp = m["output_amplitude_last_period"]
    return [
        ("y tracks r after the transient: max |y - r| < 0.01", f"{err:.4f}", err < 0.01),
        (
            "x3, x4 stay within the figure's +-1.5",
            f"[{min(xr):.3f}, {max(xr):.3f}]",
            max(abs(v) for v in xr) <= 1.5,
        ),
        (
            "u stays within the figure's -10...25",
            f"[{ur[0]:.2f}, {ur[1]:.2f}]",
            ur[0] >= -10 and ur[1] <= 25,
        ),
        (
            "output amplitude over the last period within 2 % of the reference's",
            ", ".join(f"{a:.4f}" for a in amp),
            all(abs(a - 1.0) < 0.02 for a in amp),
        ),
    ]


def _plot(outcome: ScenarioOutcome, figures_dir):
    return plot_ch2(outcome.dataset, figures_dir)


CH2_MIMO = ScenarioSpec(
    id="ch2-mimo",
    title="L1 adaptive output feedback of a non-affine MIMO nonlinear plant",
    chapter="2.4",
    figures=("2.4.1", "2.4.2", "2.4.3"),
    equations=("2.2.5", "2.3.1", "2.3.2", "2.3.3", "2.3.4"),
    reproduces="outputs y1, y2 track sinusoidal references; internal states x3, x4 and the "
    "controls stay bounded (figures 2.4.1-2.4.3)",
    params=PARAMS,
    runner=run_ch2,
    batch_runner=run_ch2_batch,
    plotter=_plot,
    outputs=(
        "result.nc",
        "metrics.json",
        "figures/fig_2_4_1_outputs.png",
        "figures/fig_2_4_2_internal_states.png",
        "figures/fig_2_4_3_controls.png",
    ),
    uncertain=UNCERTAIN,
    checks=checks_ch2,
    notes=(K_G_NOTE, SIGN_NOTE, REFERENCE_NOTE, FIG_243_NOTE),
    quick={"t_final": 8.5},
)
