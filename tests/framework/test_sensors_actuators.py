"""Measurement noise and actuator limits of the real agents in the framework loop."""

import dataclasses

import numpy as np
import pytest
from _linear_agents import ALPHA, BETA, consensus_framework, linear_agent, rk4_step

from l1coord.errors import ValidationError
from l1coord.framework import simulate_framework
from l1coord.framework.network import (
    ActuatorModel,
    SensorModel,
    gaussian_sensor_noise,
    limited_actuator,
)
from l1coord.models.agents import NonAffineAgent, UserAgent, heterogeneous

H = 1e-3


def test_the_noise_kernel_is_seeded_standard_gaussian_noise():
    from l1coord.framework.network import SensorState

    sens = SensorState(0.5, 2.0, 9)
    draws = []
    for k in range(4000):
        y = np.zeros(4)
        gaussian_sensor_noise(k, 1, y, sens)
        draws.append(y)
    d = np.array(draws)
    m = d.shape[0]
    # y = (v, q): sigma_v on the first half, sigma_q on the second
    for col, sigma in ((0, 2.0), (1, 2.0), (2, 0.5), (3, 0.5)):
        z = d[:, col] / sigma
        assert abs(z.mean()) < 4 / np.sqrt(m)
        assert abs(z.var() - 1) < 4 * np.sqrt(2 / m)
        assert abs((np.abs(z) < 1).mean() - 0.6827) < 4 * np.sqrt(0.6827 * 0.3173 / m)
    assert abs(np.corrcoef(d[:, 0], d[:, 1])[0, 1]) < 4 / np.sqrt(m)
    y = np.zeros(4)
    gaussian_sensor_noise(17, 1, y, sens)
    np.testing.assert_array_equal(y, d[17])  # a counter, not a stream


def test_the_tracker_sees_the_noisy_position_in_its_reference():
    sigma = 0.01
    fw = consensus_framework(
        heterogeneous(NonAffineAgent(), 4, seed=1), H, sensors=SensorModel(sigma_q=sigma, seed=3)
    )
    res = simulate_framework(fw, t_final=1.0, h=H, record_every=1)
    # y* = p^id + K_q (q^id - q_measured): the noise is (p^id + K_q (q^id - q) - y*) / K_q
    noise = (res.p_ideal + fw.K_q * (res.q_ideal - res.q) - res.y_star) / fw.K_q
    z = noise.ravel() / sigma
    assert abs(z.mean()) < 4 / np.sqrt(z.size)
    assert abs(z.var() - 1) < 4 * np.sqrt(2 / z.size)
    exact = simulate_framework(dataclasses.replace(fw, sensors=SensorModel()), t_final=1.0, h=H)
    np.testing.assert_array_equal(
        simulate_framework(dataclasses.replace(fw, sensors=None), t_final=1.0, h=H).x, exact.x
    )


def test_limited_agent_is_its_model_driven_by_the_clipped_rate_limited_control():
    agent = UserAgent(f=linear_agent, dim=2, nominal=(ALPHA * np.eye(2), BETA * np.eye(2)))
    u_max, rate = 1.5, 40.0
    fw = consensus_framework([agent] * 4, H, actuators=ActuatorModel(u_max=u_max, rate_max=rate))
    res = simulate_framework(fw, t_final=0.5, h=H, record_every=1)
    assert np.abs(res.u).max() > u_max  # the limits act
    for i in (0, 2):
        x = res.x[0, i].copy()
        ua = np.zeros(2)
        for k in range(res.time.size - 1):
            ua = np.clip(np.clip(res.u[k, i], -u_max, u_max), ua - rate * H, ua + rate * H)
            x = rk4_step(x, ua, H)
            np.testing.assert_allclose(res.x[k + 1, i], x, rtol=0, atol=1e-12)


def test_the_actuator_kernel_respects_both_limits():
    from l1coord.framework.network import ActuatorModel as AM

    act = AM(u_max=1.0, rate_max=10.0).state(3, 2, 0.01)
    rng = np.random.default_rng(0)
    prev = np.zeros((3, 2))
    for k in range(200):
        out = limited_actuator(k, rng.normal(scale=3.0, size=(3, 2)), act).copy()
        assert np.abs(out).max() <= 1.0
        assert np.abs(out - prev).max() <= 0.1 + 1e-15
        prev = out


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: SensorModel(sigma_q=-1.0), "sigma_q"),
        (lambda: SensorModel(sigma_v=float("nan")), "sigma_v"),
        (lambda: ActuatorModel(u_max=0.0), "u_max"),
        (lambda: ActuatorModel(rate_max=-2.0), "rate_max"),
    ],
)
def test_bad_sensor_and_actuator_settings_are_refused(make, name):
    with pytest.raises(ValidationError) as err:
        make()
    assert name in str(err.value) and "\n" not in str(err.value)
