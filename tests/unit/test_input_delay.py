"""The engine's input delay line: tau = 0 is the undelayed loop, and a delayed loop is
the plant driven by the controller's recorded output shifted by tau."""

import numpy as np
import pytest
import scipy.linalg

from l1coord.errors import L1CoordError
from l1coord.l1 import nominal_output_feedback
from l1coord.models import LinearPlant
from l1coord.references import Constant
from l1coord.scenarios import make
from l1coord.scenarios.ch2 import build_ch2
from l1coord.sim import simulate, simulate_batch
from l1coord.sim.templates import delay_steps

H = 1e-3
A, B = np.array([[-1.0, 0.3], [0.0, -0.5]]), np.array([[1.0], [0.4]])


def _loop(x0=(1.0, -0.5)):
    plant = LinearPlant(A=A, B=B, x0=np.array(x0), output_index=(0,))
    ctrl = nominal_output_feedback(
        np.array([[-3.0]]), np.array([[1.0]]), k_g=np.array([[0.0]]), T_s=H
    )  # u = -3 y
    return plant, ctrl, Constant(np.array([0.0]))


def _replay(X0, u_plant):
    """States of the plant driven by u_plant (held per step), stepped by its exact ZOH map."""
    Ad = scipy.linalg.expm(A * H)
    Bd = np.linalg.solve(A, (Ad - np.eye(2)) @ B)
    xs = [np.asarray(X0, dtype=float)]
    for uk in u_plant:
        xs.append(Ad @ xs[-1] + Bd @ uk)
    return np.array(xs)


def test_zero_delay_is_the_undelayed_ch2_loop_bit_for_bit():
    plant, ctrl, ref = build_ch2(dict(make("ch2-mimo", T_s=1e-4).values))
    kw = dict(t_final=0.3, method="rk4", record_every=1)
    a = simulate(plant, ctrl, ref, **kw)
    b = simulate(plant, ctrl, ref, input_delay=0.0, **kw)
    assert b.attrs["input_delay"] == 0.0 and "input_delay" not in a.attrs
    for name in ("x", "y", "u", "sigma_hat", "yhat"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])


@pytest.mark.parametrize("n_steps, frac", [(7, 0.0), (7, 0.25)])
def test_delayed_loop_is_the_plant_driven_by_the_shifted_output(n_steps, frac):
    tau = (n_steps + frac) * H
    plant, ctrl, ref = _loop()
    res = simulate(plant, ctrl, ref, t_final=0.5, h=H, method="exact", input_delay=tau)
    u = res.signals["u"]  # controller output at every step
    padded = np.vstack([np.zeros((n_steps + 1, 1)), u])
    k = np.arange(u.shape[0] - 1)
    cur, prev = padded[k + 1], padded[k]  # u[k - n], u[k - n - 1] (zero before t = 0)
    applied = (1 - frac) * cur + frac * prev
    np.testing.assert_allclose(res.signals["x"], _replay(plant.x0, applied), rtol=0, atol=1e-12)
    # the delay changes the run: the undelayed loop is different
    undelayed = simulate(plant, ctrl, ref, t_final=0.5, h=H, method="exact")
    assert np.abs(undelayed.signals["x"] - res.signals["x"]).max() > 1e-3


def test_batch_with_one_delay_per_case_equals_single_runs():
    taus = [0.0, 0.004, 0.0125]
    cases = [_loop((1.0, -0.5)), _loop((0.5, 1.0)), _loop((-1.0, 0.2))]
    batch = simulate_batch(cases, t_final=0.3, h=H, method="exact", input_delay=taus)
    for case, tau, res in zip(cases, taus, batch):
        one = simulate(*case, t_final=0.3, h=H, method="exact", input_delay=tau)
        np.testing.assert_array_equal(one.signals["x"], res.signals["x"])
        assert res.attrs["input_delay"] == tau


def test_delay_steps_splits_whole_and_fractional_steps():
    assert delay_steps(0.0, 1e-3) == (0, 0.0)
    assert delay_steps(0.007, 1e-3) == (7, 0.0)  # 7.000000000000001 steps
    n, a = delay_steps(0.00725, 1e-3)
    assert n == 7 and a == pytest.approx(0.25)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), "x", [0.1, 0.2]])
def test_bad_delay_is_refused_with_its_name(bad):
    with pytest.raises(L1CoordError) as err:
        simulate(*_loop(), t_final=0.01, h=H, method="exact", input_delay=bad)
    assert "input_delay" in str(err.value)
