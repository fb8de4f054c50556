"""Second-order consensus against its modal closed-form solution.

On an undirected weighted graph ``L = V diag(lambda) V^T`` (``V`` orthonormal),
the closed loop ``q'' = -L q - gamma L q'`` of :class:`Consensus` decouples in
the coordinates ``xi = V^T q``: each mode obeys ``xi'' + gamma lambda xi' + lambda xi = 0``
(Ren & Atkins 2007; dissertation ch. 7), characteristic polynomial
``s^2 + gamma lambda s + lambda``.  The solution is written here from the two
roots of that polynomial (the ``lambda = 0`` mode drifts at constant velocity);
the RK4 simulation must match it to the integrator's error, which is measured
to shrink as ``h^4``.
"""

import numpy as np
import pytest

from l1coord.cooperative import Consensus, LeaderConsensus, simulate_ideal
from l1coord.graphs import FixedTopology


def _weighted_graph(n, rng):
    """Undirected weighted graph: a path (connected) plus random chords."""
    A = np.zeros((n, n))
    for i in range(n - 1):
        A[i, i + 1] = A[i + 1, i] = rng.uniform(0.5, 2.0)
    for _ in range(n):
        i, j = rng.choice(n, 2, replace=False)
        A[i, j] = A[j, i] = rng.uniform(0.5, 2.0)
    return A


def _mode(x0, v0, lam, gamma, t):
    """``x'' + gamma lam x' + lam x = 0``, ``x(0) = x0``, ``x'(0) = v0``, at times ``t``.

    Returns position and velocity, shape ``t.shape + x0.shape``."""
    t = t[:, None]
    if lam == 0.0:
        return x0 + v0 * t, np.broadcast_to(v0, (t.shape[0],) + np.shape(v0))
    disc = complex(gamma * lam) ** 2 - 4.0 * lam
    s1 = (-gamma * lam + np.sqrt(disc)) / 2.0
    s2 = (-gamma * lam - np.sqrt(disc)) / 2.0
    assert abs(s1 - s2) > 1e-3  # distinct roots (no repeated-root form needed)
    # x = c1 e^(s1 t) + c2 e^(s2 t): c1 + c2 = x0, s1 c1 + s2 c2 = v0
    c1 = (v0 - s2 * x0) / (s1 - s2)
    c2 = (s1 * x0 - v0) / (s1 - s2)
    e1, e2 = np.exp(s1 * t), np.exp(s2 * t)
    x = c1 * e1 + c2 * e2
    v = s1 * c1 * e1 + s2 * c2 * e2
    return x.real, v.real


def modal_solution(L, gamma, q0, p0, t):
    """Closed-form ``q(t), p(t)`` of ``q'' = -L (q + gamma q')`` for symmetric ``L``."""
    lam, V = np.linalg.eigh(L)
    lam[np.abs(lam) < 1e-12] = 0.0
    xi0, eta0 = V.T @ q0, V.T @ p0
    Xi = np.empty((t.size,) + q0.shape)
    Eta = np.empty_like(Xi)
    for k, lk in enumerate(lam):
        Xi[:, k], Eta[:, k] = _mode(xi0[k], eta0[k], float(lk), gamma, t)
    return np.einsum("ik,tkd->tid", V, Xi), np.einsum("ik,tkd->tid", V, Eta)


@pytest.mark.parametrize("gamma", [0.7, 1.3, 2.5])
def test_consensus_equals_modal_closed_form(gamma):
    rng = np.random.default_rng(int(gamma * 10))
    n = 7
    A = _weighted_graph(n, rng)
    L = np.diag(A.sum(1)) - A
    q0, p0 = rng.normal(size=(n, 2)) * 3, rng.normal(size=(n, 2))
    T = 6.0
    errs = []
    for h in (0.005, 0.0025):
        run = simulate_ideal(
            Consensus(gamma=gamma),
            q0,
            p0,
            topology=FixedTopology(A),
            t_final=T,
            h=h,
            record_every=round(0.5 / h),
        )
        np.testing.assert_allclose(run.time, np.arange(13) * 0.5, rtol=0, atol=1e-12)
        q_ex, p_ex = modal_solution(L, gamma, q0, p0, run.time)
        errs.append(max(np.abs(run.q - q_ex).max(), np.abs(run.p - p_ex).max()))
    # RK4: global error O(h^4); halving h divides it by about 16
    assert errs[1] < 2e-9
    assert 8.0 < errs[0] / errs[1] < 24.0
    # the oracle is sharp: the same graph with gamma 1 % larger is far outside that error
    q_off, _ = modal_solution(L, 1.01 * gamma, q0, p0, run.time)
    assert np.abs(q_off - q_ex).max() > 1e3 * errs[1]


def test_leader_consensus_equals_modal_closed_form_of_the_errors():
    """``e = q - q_0`` obeys ``e'' = -M (e + gamma e')``, ``M = L + B`` symmetric positive
    definite, with the leader moving on a parabola."""
    rng = np.random.default_rng(5)
    n, gamma = 6, 1.7
    A = _weighted_graph(n, rng)
    b = np.zeros(n)
    b[[0, 3]] = [1.5, 0.4]
    M = np.diag(A.sum(1)) - A + np.diag(b)
    leader = np.array([[1.0, -2.0], [0.5, 0.3], [0.2, -0.1]])  # q_0, p_0, a_0 at t = 0
    q0, p0 = rng.normal(size=(n, 2)) * 3, rng.normal(size=(n, 2))
    T, h = 6.0, 0.0025
    run = simulate_ideal(
        LeaderConsensus(gamma=gamma, b=b),
        q0,
        p0,
        topology=FixedTopology(A),
        t_final=T,
        h=h,
        leader=leader,
        record_every=200,
    )
    t = run.time
    ql = leader[0] + leader[1] * t[:, None] + 0.5 * leader[2] * t[:, None] ** 2
    pl = leader[1] + leader[2] * t[:, None]
    np.testing.assert_allclose(run.leader[:, :2], ql, rtol=0, atol=1e-12)
    # the leader's acceleration a_0 is fed forward, so the errors are unforced
    e_ex, de_ex = modal_solution(M, gamma, q0 - leader[0], p0 - leader[1], t)
    np.testing.assert_allclose(run.q, ql[:, None] + e_ex, rtol=0, atol=2e-9)
    np.testing.assert_allclose(run.p, pl[:, None] + de_ex, rtol=0, atol=2e-9)


def test_switching_consensus_equals_the_chained_modal_solutions():
    """On ``[t_k, t_(k+1))`` graph ``k`` holds: the solution is the modal solution of
    that graph started from the state reached at ``t_k``."""
    from l1coord.graphs import SwitchingTopology

    rng = np.random.default_rng(31)
    n, gamma, h = 6, 1.2, 0.0025
    adj = [_weighted_graph(n, rng) for _ in range(3)]
    times = [0.0, 1.5, 3.5]
    T = 5.0
    q0, p0 = rng.normal(size=(n, 2)) * 2, rng.normal(size=(n, 2))
    run = simulate_ideal(
        Consensus(gamma=gamma),
        q0,
        p0,
        topology=SwitchingTopology(times, [FixedTopology(A) for A in adj]),
        t_final=T,
        h=h,
        record_every=100,
    )
    q_ex = np.empty_like(run.q)
    q, p = q0, p0
    bounds = times[1:] + [T]
    for k, A in enumerate(adj):
        L = np.diag(A.sum(1)) - A
        inside = (run.time >= times[k] - 1e-9) & (run.time < bounds[k] - 1e-9)
        if k == len(adj) - 1:
            inside |= np.isclose(run.time, T)
        q_ex[inside] = modal_solution(L, gamma, q, p, run.time[inside] - times[k])[0]
        qe, pe = modal_solution(L, gamma, q, p, np.array([bounds[k] - times[k]]))
        q, p = qe[0], pe[0]
    np.testing.assert_allclose(run.q, q_ex, rtol=0, atol=2e-9)
    # each switch matters: holding the first graph throughout is far off
    L0 = np.diag(adj[0].sum(1)) - adj[0]
    assert np.abs(modal_solution(L0, gamma, q0, p0, run.time)[0] - q_ex).max() > 1e-2
