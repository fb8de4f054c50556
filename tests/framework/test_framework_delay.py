"""Input delay in the framework loop: tau = 0 is the undelayed loop bit for bit, and a
delayed agent is its model driven by its tracker's recorded output shifted by tau."""

import numpy as np

from l1coord.cooperative import Consensus
from l1coord.framework import Framework, L1Tracker, simulate_framework
from l1coord.graphs import cycle
from l1coord.models.agents import NonAffineAgent, UserAgent, heterogeneous

H = 1e-3


def linear_agent(t, x, u, p, dx):
    """q' = v, v' = -10 v + 2 u (two dimensions)."""
    for k in range(2):
        dx[k] = x[2 + k]
        dx[2 + k] = -10.0 * x[2 + k] + 2.0 * u[k]


def _fw(agents, n=4, seed=3):
    rng = np.random.default_rng(seed)
    return Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=H),
        q0=rng.normal(size=(n, 2)),
        p0=rng.normal(size=(n, 2)),
    )


def test_zero_delay_is_the_undelayed_framework_loop_bit_for_bit():
    fw = _fw(heterogeneous(NonAffineAgent(), 4, seed=1))
    a = simulate_framework(fw, t_final=0.5, h=H, record_every=1)
    b = simulate_framework(fw, t_final=0.5, h=H, record_every=1, input_delay=0.0)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    assert b.attrs["input_delay"] == 0.0


def _rk4(x, u):
    def f(z):
        dz = np.empty(4)
        linear_agent(0.0, z, u, None, dz)
        return dz

    k1 = f(x)
    k2 = f(x + 0.5 * H * k1)
    k3 = f(x + 0.5 * H * k2)
    k4 = f(x + H * k3)
    return x + H / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_delayed_agent_is_its_model_driven_by_the_shifted_control():
    agent = UserAgent(f=linear_agent, dim=2, nominal=(-10.0 * np.eye(2), 2.0 * np.eye(2)))
    fw = _fw([agent] * 4)
    n_delay = 6
    res = simulate_framework(fw, t_final=0.3, h=H, record_every=1, input_delay=n_delay * H)
    for i in (0, 3):
        x = res.x[0, i].copy()
        for k in range(res.time.size - 1):
            u = res.u[k - n_delay, i] if k >= n_delay else np.zeros(2)
            x = _rk4(x, u)
            np.testing.assert_allclose(res.x[k + 1, i], x, rtol=0, atol=1e-12)
    undelayed = simulate_framework(fw, t_final=0.3, h=H, record_every=1)
    assert np.abs(undelayed.x - res.x).max() > 1e-4
