"""Shared machinery of the chapter-3 scenarios (:mod:`l1coord.scenarios.ch3`).

Parameters, the examples of :mod:`l1coord.ltv.examples`, the run of one closed loop on the
compiled engine, and the pieces of the outcome every chapter-3 scenario assembles.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..ltv import examples
from ..ltv.engine import LTVController, LTVEnginePlant
from ..ltv.examples import LTVExample
from ..references import Constant
from ..sim import simulate
from ..sim.result import SimulationResult
from .spec import Param, ScenarioSpec, UncertainParameter

__all__ = [
    "EXAMPLE_NOTE",
    "HOLD_NOTE",
    "UNCERTAIN",
    "ltv_params",
    "build_example",
    "table_grid",
    "run_loop",
    "pad",
    "decay_rate",
    "fit_window",
    "dataset_attrs",
    "case_status",
    "total_timing",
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


def ltv_params(example: str, omega: float, t_final: float) -> dict[str, Param]:
    """Parameters every chapter-3 scenario has: example, rates, disturbance, stepping."""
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


def build_example(
    values: Mapping[str, Any], omega: float | None = None, *, name: str | None = None
) -> LTVExample:
    """The LTV example named by ``example`` (or ``name``) with the sampled coefficients."""
    build = getattr(examples, name or values["example"])
    return build(
        omega=values["omega"] if omega is None else omega,
        amplitude=values["amplitude"],
        disturbance_scale=values["disturbance_scale"],
    )


def table_grid(values: Mapping[str, Any]) -> np.ndarray:
    """Time grid of the gain table: ``table_step`` over the horizon plus two steps."""
    dt = values["table_step"]
    n = int(np.ceil((values["t_final"] + 2 * values["h"]) / dt - 1e-9)) + 1
    return dt * np.arange(n)


def run_loop(
    ex: LTVExample,
    ctrl: LTVController,
    values: Mapping[str, Any],
    reference: float = 0.0,
    *,
    x0: ArrayLike | None = None,
) -> SimulationResult:
    """The example's closed loop on the engine, constant reference, not throwing."""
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


def pad(arr: np.ndarray, k: int) -> np.ndarray:
    """``arr`` padded with NaN to ``k`` rows (a run that stopped early)."""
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


def fit_window(values: Mapping[str, Any], key: str) -> tuple[float, float]:
    """The window ``values[key]`` clipped to the horizon."""
    t1, t2 = values[key]
    return (min(t1, 0.25 * values["t_final"]), min(t2, values["t_final"]))


def dataset_attrs(
    spec: ScenarioSpec, seed: int | None, values: Mapping[str, Any], extra: Mapping[str, Any]
) -> dict[str, Any]:
    """Attributes of a chapter-3 dataset: scenario, seed, parameters, then ``extra``."""
    out = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "parameters": json.dumps(spec.describe()["parameters"]),
    }
    out.update(extra)
    return out


def case_status(results: Mapping[str, SimulationResult], essential: str) -> tuple[str, str]:
    """Status of the run of case ``essential``; messages of every failed run (e.g. frozen)."""
    message = "; ".join(f"{k}: {r.message}" for k, r in results.items() if not r.ok)
    return results[essential].status.value, message


def total_timing(results: Iterable[SimulationResult]) -> dict[str, float]:
    """Compile and simulation seconds summed over the runs."""
    return {
        "compile_s": float(sum(r.attrs["timing"]["compile_s"] for r in results)),
        "simulate_s": float(sum(r.attrs["timing"]["simulate_s"] for r in results)),
    }
