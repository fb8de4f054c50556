"""Input delay in the framework loop: tau = 0 is the undelayed loop bit for bit, and a
delayed agent is its model driven by its tracker's recorded output shifted by tau."""

import numpy as np
from _linear_agents import ALPHA, BETA, consensus_framework, linear_agent, rk4_step

from l1coord.framework import simulate_framework
from l1coord.models.agents import UserAgent

H = 1e-3


def _linear_framework():
    agent = UserAgent(f=linear_agent, dim=2, nominal=(ALPHA * np.eye(2), BETA * np.eye(2)))
    return consensus_framework([agent] * 4, H)


def test_zero_delay_is_the_undelayed_framework_loop_bit_for_bit():
    # (the agents of the next test: the two tests compile the same two loops)
    fw = _linear_framework()
    a = simulate_framework(fw, t_final=0.5, h=H, record_every=1)
    b = simulate_framework(fw, t_final=0.5, h=H, record_every=1, input_delay=0.0)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    assert b.attrs["input_delay"] == 0.0


def test_delayed_agent_is_its_model_driven_by_the_shifted_control():
    fw = _linear_framework()
    n_delay = 6
    res = simulate_framework(fw, t_final=0.3, h=H, record_every=1, input_delay=n_delay * H)
    for i in (0, 3):
        x = res.x[0, i].copy()
        for k in range(res.time.size - 1):
            u = res.u[k - n_delay, i] if k >= n_delay else np.zeros(2)
            x = rk4_step(x, u, H)
            np.testing.assert_allclose(res.x[k + 1, i], x, rtol=0, atol=1e-12)
    undelayed = simulate_framework(fw, t_final=0.3, h=H, record_every=1)
    assert np.abs(undelayed.x - res.x).max() > 1e-4
