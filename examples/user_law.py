"""Your own cooperative law, as a plain Python function, in the chapter-5 framework.

Cucker-Smale alignment (Cucker and Smale, IEEE TAC 52(5), 2007) on the complete
graph of ten agents in the plane:

    u_i = (K / N) sum_j (p_j - p_i) / (1 + ||q_j - q_i||^2)^beta

with ``beta < 1/2``, so every flock aligns its velocities whatever its start.
The law runs on the ideal agents; the real agents (double integrators with a
drag the tracker does not know) follow them under the L1 tracker.

    python examples/user_law.py
"""

import numpy as np

from l1coord.cooperative import UserLaw, simulate_ideal
from l1coord.framework import Framework, L1Tracker, simulate_framework
from l1coord.graphs import complete
from l1coord.models.agents import UserAgent


def cucker_smale(t, q, p, prm, indptr, indices, weights, leader):
    """``prm = [K, beta]``; the agents ``i`` listens to are row ``i`` of the CSR graph."""
    n = q.shape[0]
    u = np.zeros_like(p)
    for i in range(n):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            r2 = np.sum((q[j] - q[i]) ** 2)
            u[i] += prm[0] / n * (p[j] - p[i]) / (1.0 + r2) ** prm[1]
    return u


def drag(t, x, u, p):
    """q' = v;  v' = -c v + (1 + 0.3 tanh(u)) u   (per axis)."""
    v = x[2:4]
    return np.concatenate((v, -p[0] * v + (1.0 + 0.3 * np.tanh(u)) * u))


def main(t_final: float = 10.0) -> dict:
    n = 10
    rng = np.random.default_rng(3)
    q0, p0 = rng.uniform(-5, 5, size=(n, 2)), rng.normal(size=(n, 2))
    law = UserLaw(cucker_smale, params=[2.0, 0.25])
    ideal = simulate_ideal(law, q0, p0, topology=complete(n), t_final=t_final, h=1e-3)
    spread = np.linalg.norm(ideal.p - ideal.p.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    agents = [
        UserAgent(f=drag, dim=2, params=[0.2 + 0.05 * i], nominal=(np.zeros((2, 2)), np.eye(2)))
        for i in range(n)
    ]
    fw = Framework(
        law=law,
        topology=complete(n),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3),
        q0=q0,
        p0=p0,
    )
    res = simulate_framework(fw, t_final=t_final, h=1e-3, record_every=10)
    out = {
        "velocity_spread_start": float(spread[0]),
        "velocity_spread_end": float(spread[-1]),
        "max_tracking_error": float(res.tracking_error().max()),
    }
    print(
        f"ideal velocity spread: {out['velocity_spread_start']:.3f} -> "
        f"{out['velocity_spread_end']:.3f};  max ||q_i - q_i^id|| = "
        f"{out['max_tracking_error']:.4f}"
    )
    return out


if __name__ == "__main__":
    main()
