"""Scenario ``l1-state-feedback`` and the documented errors of the state-feedback L1 API."""

import numpy as np
import pytest

from l1coord.errors import ValidationError
from l1coord.l1 import L1StateFeedback
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.scenarios.l1_state_feedback import L1_HF_MAX
from l1coord.sim import simulate

A_M = np.array([[0.0, 1.0], [-25.0, -10.0]])
B_M = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
KEY = "max_abs_y_minus_y_des_after_transient"

pytestmark = pytest.mark.scenario("l1-state-feedback")  # on the worker of its conformance run


@pytest.fixture(scope="module")
def outcome(quick_outcome):
    return quick_outcome("l1-state-feedback")  # the session's quick run (shared, read only)


def test_error_bound_shrinks_as_T_s_shrinks(outcome):
    sweep = sorted(outcome.metrics["adaptation_sweep"]["l1"], key=lambda s: -s["T_s"])
    errs = [s[KEY] for s in sweep]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs


def test_scenario_checks_pass(outcome):
    assert outcome.status == "success", outcome.message
    for desc, measured, passed in outcome.spec.checks(outcome):
        assert passed, f"{desc}: {measured}"
    assert outcome.dataset["x"].dims == ("tracker", "time", "state")
    assert list(outcome.dataset["tracker"].values) == ["l1", "nominal", "mrac"]


def test_mrac_high_frequency_grows_with_gamma_l1_stays_smooth(outcome):
    mr = sorted(outcome.metrics["adaptation_sweep"]["mrac"], key=lambda s: s["Gamma"])
    hf = [s["high_frequency_content_u"] for s in mr]
    assert all(b > a for a, b in zip(hf, hf[1:])), hf
    l1 = [s["high_frequency_content_u"] for s in outcome.metrics["adaptation_sweep"]["l1"]]
    assert max(l1) < L1_HF_MAX < hf[-1]


def _ctrl(**kw):
    args = dict(A_m=A_M, B_m=B_M, C=C, K=50.0, T_s=1e-3, omega_range=(0.5, 2.0))
    args.update(kw)
    return L1StateFeedback(**args)


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"A_m": [[0.0, 1.0], [25.0, -10.0]]}, "Hurwitz"),
        ({"B_um": [[1.0], [1.0]]}, "B_m\\^T B_um = 0"),
        ({"B_um": [[0.0], [0.0]]}, "'B': expected a nonsingular"),
        ({"omega_range": (2.0, 1.0)}, "omega_range"),
        ({"omega_range": (-1.0, 2.0)}, "omega_range"),
        ({"omega_0": 3.0}, "omega_0"),
        ({"C": [[-2.0, 1.0]]}, "minimum-phase"),
        ({"T_s": -1e-3}, "T_s"),
    ],
)
def test_bad_inputs_give_documented_errors(kw, match):
    with pytest.raises(ValidationError, match=match):
        _ctrl(**kw)


def test_non_minimum_phase_is_accepted_without_dynamic_compensation():
    assert _ctrl(C=[[-2.0, 1.0]], unmatched="dc").compensator is None


def test_T_s_not_a_multiple_of_h():
    ctrl = _ctrl()
    with pytest.raises(ValidationError, match="integer multiple"):
        ctrl.pack(3e-4)
    with pytest.raises(ValidationError, match="integer multiple"):
        simulate(LinearPlant(A_M, B_M), ctrl, Sinusoid(size=1), t_final=0.1, h=3e-4)
