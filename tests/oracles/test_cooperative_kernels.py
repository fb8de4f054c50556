"""Cooperative laws against an independent NumPy evaluation of their formulas.

The accelerations of flocking Algorithms 1-3 (Olfati-Saber, IEEE TAC 51(3),
2006, eqs. (23), (24), (59); dissertation ch. 6), the fixed-graph flocking law
and the formation law (dissertation ch. 8) are written here from the printed
definitions -- sigma-norm, bump ``rho_h``, action functions ``phi_alpha`` and
``phi_beta``, beta-agents of balls and walls, the formation and avoidance
potentials -- with no l1coord function, and compared on random configurations
with the kernels called as plain Python and with the compiled integrator (one
semi-implicit Euler step of ``h = 1`` from ``p``: ``p(1) - p(0) = u``).
"""

import numpy as np
import pytest

from l1coord.cooperative import (
    FixedGraphFlocking,
    FlockingAlgorithm1,
    FlockingAlgorithm2,
    FlockingAlgorithm3,
    Formation,
    proximity_neighbors,
    simulate_ideal,
)
from l1coord.graphs import FixedTopology, ProximityTopology
from l1coord.potentials import FlockingParams


# ------------------------------------------------------------------ the printed formulas
def sig_norm(z, eps):
    """``||z||_sigma = (sqrt(1 + eps ||z||^2) - 1) / eps`` (eq. (8))."""
    return (np.sqrt(1.0 + eps * np.sum(np.square(z), axis=-1)) - 1.0) / eps


def sig_grad(z, eps):
    """``sigma_eps(z) = z / sqrt(1 + eps ||z||^2)`` (eq. (9)): ``n_ij``."""
    return z / np.sqrt(1.0 + eps * np.sum(np.square(z), axis=-1, keepdims=True))


def rho(z, h):
    """Bump function (eq. (10))."""
    z = np.asarray(z, float)
    mid = 0.5 * (1.0 + np.cos(np.pi * (z - h) / (1.0 - h)))
    return np.where(z < h, 1.0, np.where(z <= 1.0, mid, 0.0))


def sigma1(z):
    return z / np.sqrt(1.0 + z * z)


def phi(z, a, b):
    """Uneven sigmoid (eq. (15)), ``c = |a - b| / sqrt(4 a b)``."""
    c = abs(a - b) / np.sqrt(4.0 * a * b)
    return 0.5 * ((a + b) * sigma1(z + c) + (a - b))


def alpha_terms(q, p, P: FlockingParams):
    """Algorithm 1 (eq. (23)) over the neighbours ``||q_j - q_i|| < r``."""
    r_a, d_a = sig_norm(np.array([P.r]), P.eps), sig_norm(np.array([P.d]), P.eps)
    dq = q[None, :, :] - q[:, None, :]  # [i, j] = q_j - q_i
    dp = p[None, :, :] - p[:, None, :]
    nbr = np.sqrt(np.sum(dq * dq, axis=-1)) < P.r
    np.fill_diagonal(nbr, False)
    z = sig_norm(dq, P.eps)
    phi_a = rho(z / r_a, P.h_alpha) * phi(z - d_a, P.a, P.b)
    a_ij = rho(z / r_a, P.h_alpha)
    grad = np.where(nbr[..., None], phi_a[..., None] * sig_grad(dq, P.eps), 0.0).sum(1)
    cons = np.where(nbr[..., None], a_ij[..., None] * dp, 0.0).sum(1)
    return grad, cons


def gamma_term(q, p, qr, pr, c1, c2, bounded=False):
    e = q - qr
    if bounded:
        e = e / np.sqrt(1.0 + np.sum(e * e, axis=-1, keepdims=True))
    return -c1 * e - c2 * (p - pr)


def beta_terms(q, p, P: FlockingParams, centres, radii, wall_pts, wall_normals, c1b, c2b):
    """Beta-agents (section VII): projections on balls and walls within ``r'``."""
    d_b = sig_norm(np.array([P.d_beta]), P.eps)
    out = np.zeros_like(q)
    for i in range(q.shape[0]):
        hats = []
        for y, R in zip(centres, radii):
            mu = R / np.linalg.norm(q[i] - y)
            a = (q[i] - y) / np.linalg.norm(q[i] - y)
            hats.append((mu * q[i] + (1 - mu) * y, mu * (np.eye(2) - np.outer(a, a)) @ p[i]))
        for y, a in zip(wall_pts, wall_normals):
            proj = np.eye(2) - np.outer(a, a)
            hats.append((proj @ q[i] + (np.eye(2) - proj) @ y, proj @ p[i]))
        for qh, ph in hats:
            if np.linalg.norm(qh - q[i]) >= P.r_beta:
                continue
            z = sig_norm(qh - q[i], P.eps)
            phi_b = rho(z / d_b, P.h_beta) * (sigma1(z - d_b) - 1.0)
            out[i] += c1b * phi_b * sig_grad(qh - q[i], P.eps)
            out[i] += c2b * rho(z / d_b, P.h_beta) * (ph - p[i])
    return out


# ------------------------------------------------------------------------- harness
def _states(rng, n, half=12.0, dim=2):
    while True:
        q = rng.uniform(-half, half, (n, dim))
        d = np.linalg.norm(q[:, None] - q[None], axis=-1) + 1e9 * np.eye(n)
        if d.min() > 0.5:
            return q, rng.normal(size=(n, dim))


def _kernel(law, q, p, csr, leader):
    out = np.zeros_like(q)
    st = law.kernel(0.0, q, p, law.pack(), *csr, leader, out)
    assert st == -1
    return out


def _compiled(law, q, p, topology, leader):
    """``u(q, p)`` from one compiled semi-implicit Euler step of ``h = 1``."""
    run = simulate_ideal(
        law,
        q,
        p,
        topology=topology,
        t_final=1.0,
        h=1.0,
        method="euler",
        leader=leader.reshape(3, q.shape[1]),
        throw=False,  # the step of h = 1 may end inside an obstacle: only its u is read
    )
    assert run.p.shape[0] == 2
    return run.p[1] - p


def _close(got, want):
    scale = np.abs(want).max()
    assert scale > 0.1
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)


LEADER = np.array([1.5, -2.0, 0.4, 0.3, 0.0, 0.0])  # q_r, p_r, a_r


@pytest.mark.parametrize(("seed", "dim"), [(0, 2), (1, 2), (2, 2), (3, 3)])
def test_algorithms_1_and_2_equal_the_printed_formulas(seed, dim):
    rng = np.random.default_rng(seed)
    P = FlockingParams(eps=0.1 + 0.05 * seed, a=4.0, b=6.0 + seed, d=6.0 + seed, c1=0.3)
    n = {2: 24, 3: 40}[dim]
    q, p = _states(rng, n, half={2: 12.0, 3: 9.0}[dim], dim=dim)
    leader = np.concatenate([LEADER[:dim], LEADER[2 : 2 + dim], np.zeros(dim)])
    grad, cons = alpha_terms(q, p, P)
    # every regime of the bump is exercised: flat part, transition, beyond r
    dist = np.linalg.norm(q[:, None] - q[None], axis=-1)
    x = sig_norm(q[:, None] - q[None], P.eps) / sig_norm(np.array([P.r]), P.eps)
    assert np.any(x < P.h_alpha) and np.any((x > P.h_alpha) & (dist < P.r))
    csr = proximity_neighbors(q, P.r, compiled=False)
    top = ProximityTopology(P.r)
    want1 = grad + cons
    want2 = want1 + gamma_term(q, p, leader[:dim], leader[dim : 2 * dim], P.c1, P.c2)
    for law, want in ((FlockingAlgorithm1(P), want1), (FlockingAlgorithm2(P), want2)):
        _close(_kernel(law, q, p, csr, leader), want)
        _close(_compiled(law, q, p, top, leader), want)


@pytest.mark.parametrize("bounded", [False, True])
def test_algorithm_3_equals_the_printed_formulas(bounded):
    rng = np.random.default_rng(4)
    P = FlockingParams(c1=0.3)
    centres, radii = np.array([[3.0, 2.0], [-8.0, 6.0]]), np.array([3.0, 1.5])
    wall_pts, wall_normals = np.array([[0.0, -13.0]]), np.array([[0.0, 1.0]])
    q, p = _states(rng, 60, half=13.0)
    outside = (np.linalg.norm(q[:, None] - centres[None], axis=-1) > radii + 0.2).all(1) & (
        q[:, 1] > -12.8
    )
    q, p = q[outside], p[outside]
    law = FlockingAlgorithm3(
        P,
        sphere_centres=centres,
        sphere_radii=radii,
        wall_points=wall_pts,
        wall_normals=wall_normals,
        c1_alpha=1.3,
        c2_alpha=0.7,
        c1_beta=9.0,
        c2_beta=5.0,
        bounded_navigation=bounded,
    )
    grad, cons = alpha_terms(q, p, P)
    beta = beta_terms(q, p, P, centres, radii, wall_pts, wall_normals, 9.0, 5.0)
    assert np.count_nonzero(np.abs(beta).sum(1)) >= 5  # several agents see an obstacle
    want = (
        1.3 * grad
        + 0.7 * cons
        + beta
        + gamma_term(q, p, LEADER[:2], LEADER[2:4], P.c1, P.c2, bounded)
    )
    _close(_kernel(law, q, p, proximity_neighbors(q, P.r, compiled=False), LEADER), want)
    _close(_compiled(law, q, p, ProximityTopology(P.r), LEADER), want)


@pytest.mark.parametrize("navigation", [False, True])
def test_fixed_graph_flocking_equals_its_formula(navigation):
    rng = np.random.default_rng(6)
    P = FlockingParams(c1=0.4)
    n = 8
    A = np.zeros((n, n))
    for i in range(n):  # a ring plus chords, weighted, undirected
        j = (i + 1) % n
        A[i, j] = A[j, i] = rng.uniform(0.5, 1.5)
    A[0, 4] = A[4, 0] = 0.8
    q, p = _states(rng, n, half=15.0)
    law = FixedGraphFlocking(P, navigation=navigation)
    d_a = sig_norm(np.array([P.d]), P.eps)
    dq = q[None, :, :] - q[:, None, :]
    dp = p[None, :, :] - p[:, None, :]
    pair = phi(sig_norm(dq, P.eps) - d_a, P.a, P.b)[..., None] * sig_grad(dq, P.eps) + dp
    want = (A[..., None] * pair).sum(1)
    if navigation:
        want += gamma_term(q, p, LEADER[:2], LEADER[2:4], P.c1, P.c2)
    top = FixedTopology(A)
    _close(_kernel(law, q, p, top.csr(), LEADER), want)
    _close(_compiled(law, q, p, top, LEADER), want)


def _formation_potential(q, A, shape, k_f, k_c, R, r_s, distance_based):
    """``V`` of the formation law (dissertation ch. 8), sums over unordered pairs."""
    n = q.shape[0]
    V = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            dq, dc = q[i] - q[j], shape[i] - shape[j]
            if A[i, j]:
                if distance_based:
                    V += A[i, j] * k_f / 4 * (dq @ dq - dc @ dc) ** 2
                else:
                    V += A[i, j] * k_f / 2 * np.sum((dq - dc) ** 2)
            s2 = dq @ dq
            V += k_c * min(0.0, (s2 - R * R) / (s2 - r_s * r_s)) ** 2
    return V


@pytest.mark.parametrize("distance_based", [False, True])
def test_formation_law_equals_minus_the_gradient_of_its_potential(distance_based):
    rng = np.random.default_rng(8)
    n, R, r_s = 6, 2.0, 0.5
    shape = 3.0 * np.column_stack(
        [np.cos(np.arange(n) * 2 * np.pi / n), np.sin(np.arange(n) * 2 * np.pi / n)]
    )
    A = np.zeros((n, n))
    for i in range(n):
        for j in (i + 1, i + 2):
            A[i, j % n] = A[j % n, i] = rng.uniform(0.5, 1.5)
    k_f, k_v, k_d, k_c = 1.3, 0.8, 0.6, 2.5
    law = Formation(
        shape=shape,
        k_f=k_f,
        k_v=k_v,
        detection_radius=R,
        safety_radius=r_s,
        k_c=k_c,
        k_d=k_d,
        distance_based=distance_based,
    )
    # near the shape, but with pairs inside the detection radius
    q = shape + rng.normal(scale=0.6, size=shape.shape)
    q[1] = q[0] + [1.2, 0.3]
    p = rng.normal(size=(n, 2))
    assert np.linalg.norm(q[1] - q[0]) < R
    leader = np.array([0.5, -0.5, 0.3, 0.2, 0.1, -0.2])
    # -grad V by central differences of V (smooth here: V_col is C^1 at s = R)
    grad = np.zeros_like(q)
    step = 1e-6
    for i in range(n):
        for k in range(2):
            e = np.zeros_like(q)
            e[i, k] = step
            grad[i, k] = (
                _formation_potential(q + e, A, shape, k_f, k_c, R, r_s, distance_based)
                - _formation_potential(q - e, A, shape, k_f, k_c, R, r_s, distance_based)
            ) / (2 * step)
    damping = k_v * (A[..., None] * (p[:, None, :] - p[None, :, :])).sum(1)
    want = -grad - damping + leader[4:6] - k_d * (p - leader[2:4])
    top = FixedTopology(A)
    for got in (_kernel(law, q, p, top.csr(), leader), _compiled(law, q, p, top, leader)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-7 * np.abs(want).max())
    # the avoidance term is active: without it the law would differ well beyond that
    no_col = Formation(
        shape=shape,
        k_f=k_f,
        k_v=k_v,
        detection_radius=R,
        safety_radius=r_s,
        k_c=1e-9,
        k_d=k_d,
        distance_based=distance_based,
    )
    assert np.abs(_kernel(no_col, q, p, top.csr(), leader) - want).max() > 1e-3
