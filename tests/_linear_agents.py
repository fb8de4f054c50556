"""Agents shared by the framework tests: a linear double-integrator agent and a small
consensus framework (for the tests that compare the loop with the agent's own model),
and the framework scenarios' heterogeneous group (for the tests of properties that hold
for any uncertain agents: their loops are the scenarios' loops, compiled once)."""

import numpy as np

from l1coord.cooperative import Consensus
from l1coord.framework import Framework, L1Tracker
from l1coord.graphs import cycle

#: The agent's per-axis model ``v' = ALPHA v + BETA u``.
ALPHA, BETA = -10.0, 2.0


def linear_agent(t, x, u, p, dx):
    """q' = v, v' = -10 v + 2 u (two dimensions)."""
    for k in range(2):
        dx[k] = x[2 + k]
        dx[2 + k] = -10.0 * x[2 + k] + 2.0 * u[k]


def scenario_agents(n):
    """The chapter-6 and chapter-7 scenarios' group of ``n`` agents in the plane (nominal
    parameters): varying-gain agents at even indices, internal-dynamics agents at odd ones."""
    from l1coord import scenarios
    from l1coord.scenarios.framework_scenarios import make_agents

    return make_agents(dict(scenarios.get("ch7-consensus").values), "affine", n, None)


def rk4_step(x, u, h):
    """One classical RK4 step of :func:`linear_agent` with ``u`` held."""

    def f(z):
        dz = np.empty(4)
        linear_agent(0.0, z, u, None, dz)
        return dz

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def consensus_framework(agents, h, n=4, seed=3, tracker=None, **kw):
    """Second-order consensus on the ``n``-cycle with random initial ideal states
    (seeded) and, by default, an L1 tracker sampled at ``h``."""
    rng = np.random.default_rng(seed)
    return Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=h) if tracker is None else tracker,
        q0=rng.normal(size=(n, 2)),
        p0=rng.normal(size=(n, 2)),
        **kw,
    )
