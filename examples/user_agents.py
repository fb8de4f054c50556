"""Your own uncertain agents, as plain Python functions, in the chapter-5 framework.

Eight agents in the plane with a drag and a non-affine input you write yourself
(``x = (q, v)``; ``q' = v``), reaching consensus on a cycle graph.  Each real
agent is driven by an L1 tracker to follow its ideal agent; the nominal tracker
(fixed gains on the stated nominal model ``v' = -0.5 v + 2 u``) is shown beside it.

    python examples/user_agents.py
"""

import numpy as np

from l1coord.cooperative import Consensus
from l1coord.framework import Framework, L1Tracker, NominalTracker, simulate_framework
from l1coord.graphs import cycle
from l1coord.models.agents import UserAgent


def boat(t, x, u, p):
    """q' = v;  v' = -c v |v| + (b + 0.5 tanh(u)) u + 0.2 sin(q)   (per axis)."""
    q, v = x[:2], x[2:4]
    dv = -p[0] * v * np.abs(v) + (p[1] + 0.5 * np.tanh(u)) * u + 0.2 * np.sin(q)
    return np.concatenate((v, dv))


def main(t_final: float = 10.0) -> dict:
    n = 8
    rng = np.random.default_rng(7)
    q0, p0 = rng.uniform(-10, 10, size=(n, 2)), rng.normal(size=(n, 2))
    agents = [
        UserAgent(
            f=boat,
            dim=2,
            params=[0.4 + 0.1 * i, 2.0 + 0.2 * (i % 3)],
            nominal=(-0.5 * np.eye(2), 2.0 * np.eye(2)),
        )
        for i in range(n)
    ]
    errors = {}
    for tracker in (L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3), NominalTracker(a_m=-10.0)):
        fw = Framework(
            law=Consensus(gamma=1.0),
            topology=cycle(n),
            agents=agents,
            tracker=tracker,
            q0=q0,
            p0=p0,
        )
        res = simulate_framework(fw, t_final=t_final, h=1e-3, record_every=10)
        errors[tracker.name] = float(res.tracking_error().max())
        print(f"{tracker.name:>8}: max ||q_i - q_i^id|| = {errors[tracker.name]:.4f}")
    return errors


if __name__ == "__main__":
    main()
