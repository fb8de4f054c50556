"""Every bad input of the chapter-2 controller, the engine and the registry gives its error."""

import math

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.errors import (
    CompilationError,
    L1CoordError,
    ParameterTypeError,
    ShapeError,
    SimulationError,
    UnknownNameError,
    ValidationError,
)
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Ch2MimoPlant, LinearPlant, Plant
from l1coord.references import Sinusoid
from l1coord.sim import simulate

GOOD = dict(A_m=-100 * np.eye(2), B_m=np.diag([1.0, 5.0]), W=-np.eye(2), k=80.0, T_s=1e-4)


@pytest.mark.parametrize(
    "change,exc,pattern",
    [
        (dict(A_m=np.eye(2)), ValidationError, "'A_m': expected a Hurwitz matrix"),
        (dict(A_m=np.ones((2, 3))), ShapeError, "'A_m': expected a square matrix"),
        (dict(B_m=np.zeros((2, 2))), ValidationError, "'B_m': expected a nonsingular matrix"),
        (dict(B_m=np.eye(3)), ShapeError, "'B_m': expected a 2x2 matrix"),
        (dict(W=np.eye(2)), ValidationError, "'W': expected a Hurwitz matrix"),
        (dict(k=0.0), ValidationError, "'k': expected a positive number"),
        (dict(k=-3.0), ValidationError, "'k': expected a positive number"),
        (dict(T_s=0.0), ValidationError, "'T_s': expected a positive number"),
        (dict(T_s=-1e-3), ValidationError, "'T_s': expected a positive number"),
        (dict(k="big"), ParameterTypeError, "'k': expected a real number"),
        (dict(A_m=[[np.nan, 0], [0, -1]]), ValidationError, "'A_m': expected finite values"),
        (dict(k_g=np.eye(3)), ShapeError, "'k_g'"),
    ],
)
def test_controller_validation(change, exc, pattern):
    with pytest.raises(exc, match=pattern):
        L1OutputFeedback(**{**GOOD, **change})


def test_errors_are_library_and_builtin_subclasses():
    with pytest.raises(ValueError):
        L1OutputFeedback(**{**GOOD, "k": -1.0})
    with pytest.raises(L1CoordError):
        L1OutputFeedback(**{**GOOD, "k": -1.0})
    with pytest.raises(TypeError):
        L1OutputFeedback(**{**GOOD, "k": "x"})


def test_T_s_must_be_a_multiple_of_h():
    ctrl = L1OutputFeedback(**GOOD)
    with pytest.raises(
        ValidationError, match="'T_s': expected an integer multiple of the integration step h=3e-05"
    ):
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=0.1, h=3e-5)
    with pytest.raises(ValidationError, match="'t_final'"):
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=0.10005, h=1e-4)


def test_shape_mismatches_between_plant_controller_reference():
    ctrl = L1OutputFeedback(**GOOD)
    with pytest.raises(ShapeError, match="'controller'"):
        simulate(LinearPlant(-np.eye(3), np.eye(3)), ctrl, Sinusoid(), t_final=0.01)
    with pytest.raises(ShapeError, match="'reference': expected 2 channels"):
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(size=3), t_final=0.01)


def test_nonfinite_initial_state():
    with pytest.raises(ValidationError, match="'x0': expected finite values"):
        Ch2MimoPlant(x0=[0.0, math.nan, 0.0, 0.0])
    with pytest.raises(ShapeError, match="'x0'"):
        Ch2MimoPlant(x0=[0.0, 0.0])


def test_unknown_method_and_exact_without_stepper():
    ctrl = L1OutputFeedback(**GOOD)
    with pytest.raises(ValidationError, match="'method'"):
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=0.01, method="rk45")
    with pytest.raises(ValidationError, match="'method'.*no exact stepper"):
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=0.01, method="exact")


def test_divergence_reports_time_and_state_or_returns_status():
    ctrl = L1OutputFeedback(**{**GOOD, "B_m": np.diag([-1.0, 5.0])})
    with pytest.raises(SimulationError, match=r"diverged at t = .* x\[\d\]") as info:
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=2.0)
    assert 0 < info.value.time < 2.0 and info.value.index in range(4)
    res = simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=2.0, throw=False)
    assert res.status.value == "diverged" and "diverged" in res.message
    assert np.all(np.isfinite(res["x"]))  # only complete records are kept
    assert res.time[-1] <= info.value.time


def test_scenario_registry_errors():
    with pytest.raises(UnknownNameError, match="did you mean 'ch2-mimo'"):
        scenarios.get("ch2_mimo")
    with pytest.raises(UnknownNameError, match="no parameter 'TS'; did you mean 'T_s'"):
        scenarios.make("ch2-mimo", TS=1e-3)
    with pytest.raises(ParameterTypeError, match="'record_every'"):
        scenarios.make("ch2-mimo", record_every=2.5)
    with pytest.raises(ValidationError, match="'reference': expected one of"):
        scenarios.make("ch2-mimo", reference="square")
    with pytest.raises(ParameterTypeError, match="'seed'"):
        scenarios.run(scenarios.make("ch2-mimo", t_final=0.01), seed=-1)


def test_plant_function_errors():
    with pytest.raises(ParameterTypeError, match="'f'"):
        Plant(f=lambda t, x: x, n_states=1, n_inputs=1, output=(0,))
    with pytest.raises(ShapeError, match="'output'"):
        Plant(f=_ok_plant, n_states=1, n_inputs=1, output=(3,))
    with pytest.raises(ValidationError, match="'n_outputs'"):
        Plant(f=_ok_plant, n_states=1, n_inputs=1, output=_out)


def _ok_plant(t, x, u, p):
    return -x + u


def _out(t, x, p):
    return x


class _Opaque:
    gain = 2.0


_OPAQUE = _Opaque()


def _uncompilable_plant(t, x, u, p):
    return -_OPAQUE.gain * x + u  # a Python object: Numba cannot compile this


def test_uncompilable_plant_names_the_function():
    plant = Plant(f=_uncompilable_plant, n_states=1, n_inputs=1, output=(0,))
    ctrl = L1OutputFeedback(A_m=-np.eye(1), B_m=np.eye(1), W=-np.eye(1), k=10.0, T_s=1e-3)
    # refused before Numba sees it: an object's value cannot be keyed in the loop cache
    with pytest.raises(
        CompilationError,
        match="plant function '_uncompilable_plant' reads the global '_OPAQUE', a _Opaque",
    ):
        simulate(plant, ctrl, Sinusoid(size=1), t_final=0.01)
