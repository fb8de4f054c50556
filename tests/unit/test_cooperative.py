"""Cooperative laws on ideal agents: invariants, closed forms, cross-checks, bad input."""

import functools
import math

import numpy as np
import pytest
from _csr import with_room
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from l1coord import potentials as pt
from l1coord.cooperative import (
    Consensus,
    FixedGraphFlocking,
    FlockingAlgorithm1,
    FlockingAlgorithm2,
    FlockingAlgorithm3,
    Formation,
    LeaderConsensus,
    flocking_alpha_accel,
    flocking_beta_accel,
    flocking_fixed_accel,
    formation_accel,
    proximity_neighbors,
    simulate_ideal,
)
from l1coord.errors import ParameterTypeError, ShapeError, SimulationError, ValidationError
from l1coord.graphs import (
    FixedTopology,
    ProximityTopology,
    SwitchingTopology,
    complete,
    cycle,
    path,
    random_connected,
)
from l1coord.metrics.coordination import (
    consensus_disagreement,
    deviation_energy,
    formation_error,
    hamiltonian,
    min_distance,
    relative_connectivity,
    velocity_mismatch,
)
from l1coord.potentials import FlockingParams

P = FlockingParams()
PROX = ProximityTopology(P.r)


def grid(nx_, ny, spacing, jitter, rng):
    g = np.stack(np.meshgrid(np.arange(nx_), np.arange(ny)), -1).reshape(-1, 2).astype(float)
    return spacing * g + rng.uniform(-jitter, jitter, g.shape)


def brute_neighbours(q, r):
    d2 = ((q[:, None] - q[None]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    return [np.flatnonzero(row < r * r) for row in d2]


def alpha_force_numpy(q, p, params):
    """Algorithm 1 from the NumPy potential gradients (independent of the kernel)."""
    u = np.zeros_like(q)
    for i, nb in enumerate(brute_neighbours(q, params.r)):
        for j in nb:
            z = pt.sigma_norm(q[j] - q[i], params.eps)
            u[i] += -pt.alpha_potential_grad(q[i], q[j], params)
            u[i] += pt.bump(z / params.r_alpha, params.h_alpha) * (p[j] - p[i])
    return u


# ----------------------------------------------------------------------------- neighbours
@pytest.mark.parametrize("dim", [2, 3])
def test_cell_list_and_dense_give_same_neighbours_and_forces(dim):
    rng = np.random.default_rng(10 + dim)
    n = 400
    q = rng.uniform(0, 60 if dim == 2 else 25, (n, dim))
    q[5] = q[6] + 1e-9  # nearly coincident pair
    cell = proximity_neighbors(q, P.r, "cell")
    dense = proximity_neighbors(q, P.r, "dense")
    for a, b in zip(cell, dense):
        np.testing.assert_array_equal(a, b)
    ref = brute_neighbours(q, P.r)
    for i in range(n):
        assert cell[1][cell[0][i] : cell[0][i + 1]].tolist() == ref[i].tolist()
    assert cell[1].size > 4 * n  # non-trivial neighbourhoods
    p = rng.normal(size=(n, dim))
    prm, lead = P.pack(), np.zeros(3 * dim)
    out_c, out_d = np.empty((n, dim)), np.empty((n, dim))
    flocking_alpha_accel(0.0, q, p, prm, *cell, lead, out_c)
    flocking_alpha_accel(0.0, q, p, prm, *dense, lead, out_d)
    np.testing.assert_allclose(out_c, out_d, rtol=0, atol=1e-12)


def test_cell_list_plain_python_matches_compiled_and_handles_spread():
    rng = np.random.default_rng(1)
    q = rng.uniform(0, 30, (80, 2))
    q[0] = [1e5, -3e4]  # far outlier: a sparse grid handled by hashing
    a = proximity_neighbors(q, 2.5, "cell", compiled=False)
    b = proximity_neighbors(q, 2.5, "cell")
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert a[0][1] == 0  # the outlier has no neighbour


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("layout", ["compact", "spread"])
def test_grid_hashed_and_dense_agree(dim, layout):
    rng = np.random.default_rng(30 + dim)
    n = 300
    side = {1: 900.0, 2: 60.0, 3: 25.0}[dim]
    q = rng.uniform(0, side, (n, dim))
    if layout == "spread":  # bounding box far too large for the dense grid: hashed fallback
        q[:3] *= 1e6
    q[7] = q[8]  # a pair just inside the range ...
    q[7, 0] += P.r * (1 - 1e-12)
    q[10] = 0.0  # ... and one exactly at it (not neighbours: strict)
    q[9] = 0.0
    q[9, 0] = P.r
    ref = proximity_neighbors(q, P.r, "dense")
    for method in ("grid", "hashed", "cell", "auto"):
        for compiled in (True, False) if dim == 2 else (True,):
            got = proximity_neighbors(q, P.r, method, compiled=compiled)
            for a, b in zip(got, ref):
                np.testing.assert_array_equal(a, b, err_msg=f"{method} {compiled}")
    rows = brute_neighbours(q, P.r)
    assert 8 in rows[7] and 10 not in rows[9]


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_grid_gives_the_dense_arrays_for_every_split_of_its_first_axis(dim):
    # the grid's cells are a quarter radius wide along the first axis, or wider (a split of
    # 3, 2, 1) when the bounding box would need too many cells, and hashed beyond; boxes
    # stretched along that axis take every split in turn
    from l1coord.cooperative.neighbors import cell_list_table_size

    rng = np.random.default_rng(60 + dim)
    n = 200
    cells = 2 * cell_list_table_size(n)
    side = P.r * (1 + 1e-9)
    seen = set()
    for stretch in np.geomspace(1.0, 2000.0, 40):
        extent = np.full(dim, 2.0 * P.r)
        extent[0] *= stretch
        q = rng.uniform(0.0, 1.0, (n, dim)) * extent
        span = q.max(axis=0) - q.min(axis=0)
        rest = np.prod(np.floor(span[1:] / side) + 1.0)
        fits = [f for f in (4, 3, 2, 1) if (np.floor(span[0] * f / side) + 1.0) * rest <= cells]
        seen.add(fits[0] if fits else "hashed")
        ref = proximity_neighbors(q, P.r, "dense")
        for compiled in (True, False) if dim == 2 else (True,):
            got = proximity_neighbors(q, P.r, "grid", compiled=compiled)
            for a, b in zip(got, ref):
                np.testing.assert_array_equal(a, b, err_msg=f"stretch {stretch} {compiled}")
    assert seen == {4, 3, 2, 1, "hashed"}, seen


def test_cell_list_reports_overflow_and_writes_complete_indptr():
    from l1coord.cooperative.neighbors import cell_list_work_size, proximity_grid

    rng = np.random.default_rng(3)
    q = rng.uniform(0, 20, (100, 2))
    indptr_ref, indices_ref, _ = proximity_neighbors(q, P.r, "dense")
    small = 10
    indptr = np.zeros(101, np.int64)
    work = np.zeros(cell_list_work_size(100, 2), np.int64)
    nnz = proximity_grid(q, P.r, work, indptr, np.zeros(small, np.int64), np.zeros(small))
    assert nnz == indices_ref.size > small
    np.testing.assert_array_equal(indptr, indptr_ref)


def _assert_symmetric_kernels_equal_per_law(q, p, lead, csr, sym_csr, centre):
    # the symmetric kernels of Algorithms 1-3 on sym_csr give the per-law kernels' result on
    # csr bit for bit, with no collision
    from l1coord.cooperative.flocking import (
        flocking_alpha_symmetric_accel,
        flocking_beta_symmetric_accel,
        flocking_gamma_symmetric_accel,
    )

    n, dim = q.shape
    law3 = FlockingAlgorithm3(
        P,
        sphere_centres=[[centre] * dim],
        sphere_radii=[3.0],
        wall_points=[[0.0] * (dim - 1) + [-3.0]],
        wall_normals=[[0.0] * (dim - 1) + [1.0]],
    )
    cases = [
        (flocking_alpha_symmetric_accel, flocking_alpha_accel, P.pack()),
        (flocking_gamma_symmetric_accel, FlockingAlgorithm2.kernel, P.pack()),
        (flocking_beta_symmetric_accel, flocking_beta_accel, law3.pack()),
    ]
    for symmetric, kernel, prm in cases:
        ref, got = np.empty((n, dim)), np.empty((n, dim))
        assert kernel(0.0, q, p, prm, *csr, lead, ref) == -1
        assert symmetric(0.0, q, p, prm, *sym_csr, lead, got) == -1
        np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("dim", [2, 3])
def test_symmetric_pair_evaluation_equals_per_law_kernels_bitwise(dim):
    from l1coord.cooperative.flocking import flocking_alpha_symmetric_accel

    rng = np.random.default_rng(40 + dim)
    n = 120
    q = rng.uniform(0, 40 if dim == 2 else 18, (n, dim))
    p = rng.normal(size=(n, dim))
    csr = proximity_neighbors(q, P.r)
    lead = rng.normal(size=3 * dim)
    _assert_symmetric_kernels_equal_per_law(q, p, lead, csr, csr, -20.0)
    # the sum of the alpha forces vanishes (pairwise antisymmetry): Newton's third law
    out = np.empty((n, dim))
    flocking_alpha_symmetric_accel(0.0, q, p, P.pack(), *csr, lead, out)
    assert np.abs(out.sum(axis=0)).max() < 1e-12 * np.abs(out).sum()
    # a coincident pair is flagged at the smaller index, as by the per-law kernel
    q[50] = q[20]
    csr = proximity_neighbors(q, P.r)
    assert (
        flocking_alpha_symmetric_accel(0.0, q, p, P.pack(), *csr, lead, out)
        == flocking_alpha_accel(0.0, q, p, P.pack(), *csr, lead, out)
        == 20
    )


@functools.cache
def _compiled_symmetric_alpha():
    from numba import njit

    from l1coord.cooperative.flocking import flocking_alpha_symmetric_accel

    return njit(flocking_alpha_symmetric_accel)


@functools.cache
def _compiled_row_alpha():
    from numba import njit

    return njit(flocking_alpha_accel)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("room", [0, 31, 32, 100, 10_000])
def test_blocked_pair_terms_equal_the_per_law_kernels_bitwise(room, dim):
    # with no room (or less than two blocks of 16) one pair at a time; with 32 slots,
    # blocks of 16 entries and a clump whose rows are longer than a block; with more room,
    # blocks of 50 and of 256 entries
    from l1coord.cooperative.flocking import _PAIR_BLOCK, flocking_alpha_symmetric_accel

    assert _PAIR_BLOCK == 256
    rng = np.random.default_rng(7)
    n = 400
    q = rng.uniform(0, 120 if dim == 2 else 40, (n, dim))
    q[:40] = rng.uniform(0, 3.0, (40, dim))  # a clump: rows of about 40 entries
    p = rng.normal(size=(n, dim))
    lead = rng.normal(size=3 * dim)
    csr = proximity_neighbors(q, P.r)
    assert np.diff(csr[0]).max() > 32  # rows longer than the smallest blocks
    assert csr[1].size > 4 * n  # and many pairs outside the clump
    roomy = with_room(csr, room)
    _assert_symmetric_kernels_equal_per_law(q, p, lead, csr, roomy, 60.0)
    ref = np.empty((n, dim))
    # compiled: the vectorised pair terms give the same bits
    got = np.empty((n, dim))
    assert _compiled_symmetric_alpha()(0.0, q, p, P.pack(), *roomy, lead, got) == -1
    flocking_alpha_accel(0.0, q, p, P.pack(), *csr, lead, ref)
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(roomy[2][: csr[2].size], 1.0)  # the graph's weights kept
    # the per-law (row-wise) kernel blocks its pair terms too, with any weights: with room
    # it gives its one-pair-at-a-time result, plain and compiled
    weighted = (csr[0], csr[1], rng.uniform(0.5, 1.5, csr[2].size))
    flocking_alpha_accel(0.0, q, p, P.pack(), *weighted, lead, ref)
    for kernel in (flocking_alpha_accel, _compiled_row_alpha()):
        got = np.empty((n, dim))
        assert kernel(0.0, q, p, P.pack(), *with_room(weighted, room), lead, got) == -1
        np.testing.assert_array_equal(got, ref)
    # a coincident pair is flagged at the smaller index, inside the clump and outside it
    for a, b in ((30, 12), (300, 150)):
        qc = q.copy()
        qc[a] = qc[b]
        csr = proximity_neighbors(qc, P.r)
        expect = flocking_alpha_accel(0.0, qc, p, P.pack(), *csr, lead, ref)
        assert expect == min(a, b)
        for kernel in (flocking_alpha_symmetric_accel, flocking_alpha_accel):
            assert kernel(0.0, qc, p, P.pack(), *with_room(csr, room), lead, got) == expect


def test_compiled_integrator_is_a_cached_generated_module():
    import os
    import pathlib
    import sys

    from l1coord.cooperative.ideal import compiled_integrator
    from l1coord.sim.codegen import cache_dir

    run = simulate_ideal(
        Consensus(1.0),
        [[0.0, 0.0], [1.0, 0.0]],
        np.zeros((2, 2)),
        topology=path(2),
        t_final=0.1,
        h=0.01,
    )
    assert run.status == "success"
    fn = compiled_integrator(Consensus(1.0))
    modname = fn.py_func.__module__
    assert modname.startswith("l1coord_loop_ideal_")
    src = pathlib.Path(sys.modules[modname].__file__)
    assert src.parent == cache_dir() and "cache=True" in src.read_text()
    # the module binds the one law it runs, and no other
    text = src.read_text()
    assert "'consensus_accel'" in text
    for other in ("flocking_alpha", "flocking_fixed_accel", "formation_accel", "leader_consensus"):
        assert other not in text
    numba_dir = pathlib.Path(os.environ["NUMBA_CACHE_DIR"])
    assert any(numba_dir.rglob(f"{modname}.run-*.nbi")), "no Numba cache index written"


def test_alpha_kernel_equals_numpy_gradient_law():
    rng = np.random.default_rng(2)
    q = grid(5, 4, 6.0, 1.5, rng)
    p = rng.normal(size=q.shape)
    out = np.empty_like(q)
    flocking_alpha_accel(0.0, q, p, P.pack(), *proximity_neighbors(q, P.r), np.zeros(6), out)
    np.testing.assert_allclose(out, alpha_force_numpy(q, p, P), rtol=1e-10, atol=1e-12)


# ----------------------------------------------------------------------------- flocking
def test_algorithm1_conserves_mean_velocity_and_hamiltonian_decreases():
    rng = np.random.default_rng(4)
    q0 = grid(5, 4, 6.5, 1.0, rng)
    p0 = rng.uniform(-1, 1, q0.shape)
    run = simulate_ideal(
        FlockingAlgorithm1(P), q0, p0, topology=PROX, t_final=10.0, h=0.01, record_every=10
    )
    assert run.status == "success"
    drift = np.abs(run.p.mean(axis=1) - p0.mean(axis=0)).max()
    assert drift < 1e-12
    H = hamiltonian(run.q, run.p, P)
    assert np.all(np.diff(H) <= 1e-9 * abs(H[0]))
    assert H[-1] < H[0] - 1.0  # it really dissipates


def test_fifty_agent_algorithm2_flock():
    rng = np.random.default_rng(0)
    q0 = grid(10, 5, 5.0, 1.5, rng)
    p0 = rng.uniform(-2, 2, q0.shape)
    leader = np.array([[20.0, 10.0], [1.0, 0.5]])
    run = simulate_ideal(
        FlockingAlgorithm2(P),
        q0,
        p0,
        topology=PROX,
        t_final=60.0,
        h=0.01,
        leader=leader,
        record_every=500,
    )
    assert run.status == "success"
    q, p = run.q[-1], run.p[-1]
    assert relative_connectivity(q, r=P.r) == 1.0
    assert velocity_mismatch(run.p[0]) > 1.0
    assert velocity_mismatch(p) < 1e-3  # velocities agree
    np.testing.assert_allclose(p.mean(axis=0), [1.0, 0.5], atol=1e-3)  # ... with the leader
    assert deviation_energy(q, P.d, P.r) < 1.0  # rms spacing error < 1 (d = 7)
    assert min_distance(q) > 0.5 * P.d


def test_fixed_graph_flocking_kernel_and_invariants():
    rng = np.random.default_rng(5)
    g = random_connected(8, 0.3, 3)
    q = rng.uniform(-10, 10, (8, 3))
    p = rng.normal(size=(8, 3))
    out = np.empty_like(q)
    flocking_fixed_accel(0.0, q, p, FixedGraphFlocking(P).pack(), *g.csr(), np.zeros(9), out)
    ref = np.zeros_like(q)
    for i in range(8):
        for j in g.in_neighbors(i):
            ref[i] += -pt.fixed_alpha_potential_grad(q[i], q[j], P) + (p[j] - p[i])
    np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-12)
    # beyond r the fixed edges keep pulling (no cutoff): a stretched pair contracts
    run = simulate_ideal(
        FixedGraphFlocking(P),
        [[0.0, 0.0], [30.0, 0.0]],
        np.zeros((2, 2)),
        topology=path(2),
        t_final=20.0,
        h=0.01,
        record_every=100,
    )
    dist = np.linalg.norm(run.q[:, 1] - run.q[:, 0], axis=1)
    assert dist[-1] == pytest.approx(P.d, abs=1e-3)
    np.testing.assert_allclose(run.p.mean(axis=1), 0.0, atol=1e-12)


def _obstacle_case():
    return FlockingAlgorithm3(
        P,
        sphere_centres=[[10.0, 0.0]],
        sphere_radii=[3.0],
        wall_points=[[0.0, -5.0]],
        wall_normals=[[0.0, 2.0]],
    )


def test_algorithm3_beta_terms_are_obstacle_gradients():
    law = _obstacle_case()
    q = np.array([[5.5, 1.0], [-20.0, -2.0], [40.0, 40.0]])  # near sphere; near wall; free
    p = np.zeros_like(q)
    out = np.empty_like(q)
    st_ = flocking_beta_accel(0.0, q, p, law.pack(), *proximity_neighbors(q, P.r), np.zeros(6), out)
    assert st_ == -1
    gamma = -P.c1 * q  # leader at rest at the origin, p = 0
    np.testing.assert_allclose(
        out[0] - gamma[0],
        -law.c1_beta * pt.sphere_potential_grad(q[0], [10.0, 0.0], 3.0, P),
        rtol=1e-10,
    )
    np.testing.assert_allclose(
        out[1] - gamma[1],
        -law.c1_beta * pt.wall_potential_grad(q[1], [0, -5.0], [0, 1.0], P),
        rtol=1e-10,
    )
    np.testing.assert_allclose(out[2], gamma[2], rtol=1e-12)
    # an agent inside the ball is a collision
    q[0] = [9.0, 0.5]
    assert (
        flocking_beta_accel(0.0, q, p, law.pack(), *proximity_neighbors(q, P.r), np.zeros(6), out)
        == 0
    )


def test_algorithm3_avoids_sphere_on_the_way_to_the_leader():
    law = FlockingAlgorithm3(P, sphere_centres=[[30.0, 1.0]], sphere_radii=[4.0])
    rng = np.random.default_rng(6)
    q0 = grid(3, 3, 6.0, 0.5, rng) - [6.0, 6.0]
    run = simulate_ideal(
        law,
        q0,
        np.zeros_like(q0),
        topology=PROX,
        t_final=60.0,
        h=0.01,
        leader=[[60.0, 0.0], [0.0, 0.0]],
        record_every=20,
    )
    assert run.status == "success"
    gap = np.linalg.norm(run.q - [30.0, 1.0], axis=2).min() - 4.0
    assert gap > 0.5
    assert np.linalg.norm(run.q[-1].mean(axis=0) - [60.0, 0.0]) < 5.0  # passed the obstacle


# ----------------------------------------------------------------------------- consensus
def test_consensus_reaches_moving_average():
    rng = np.random.default_rng(7)
    g = random_connected(12, 0.2, 11)
    q0, p0 = rng.normal(size=(12, 2)) * 5, rng.normal(size=(12, 2))
    T = 60.0
    run = simulate_ideal(
        Consensus(gamma=1.5), q0, p0, topology=g, t_final=T, h=0.01, record_every=100
    )
    target_q = q0.mean(axis=0) + T * p0.mean(axis=0)
    np.testing.assert_allclose(run.q[-1], np.broadcast_to(target_q, (12, 2)), atol=1e-6)
    np.testing.assert_allclose(run.p[-1], np.broadcast_to(p0.mean(axis=0), (12, 2)), atol=1e-6)
    # the average is exact at every recorded time
    np.testing.assert_allclose(
        run.q.mean(axis=1), q0.mean(0) + run.time[:, None] * p0.mean(0), atol=1e-10
    )


def test_consensus_cycle50_decays_at_slowest_mode_rate():
    n, gamma = 50, 1.0
    g = cycle(n)
    law = Consensus(gamma=gamma)
    lam = np.linalg.eigvalsh(g.laplacian())
    rates = law.modal_rates(lam)
    slow = rates.min()
    # independent check of the modal formula for the slowest mode: lambda_2 = 2 - 2 cos(2 pi/n)
    lam2 = 2 - 2 * math.cos(2 * math.pi / n)
    roots = np.roots([1.0, gamma * lam2, lam2])
    assert slow == pytest.approx(-roots.real.max(), rel=1e-10)
    assert np.sort(rates)[2] > 3 * slow  # well separated from the next mode pair
    rng = np.random.default_rng(8)
    q0, p0 = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    run = simulate_ideal(law, q0, p0, topology=g, t_final=700.0, h=0.05, record_every=10)
    dis = consensus_disagreement(run.q)
    period = 2 * math.pi / abs(roots.imag.max())
    # envelope: maxima over windows of one oscillation period, from t = 150 s
    t0, env_t, env = 150.0, [], []
    while t0 + period <= run.time[-1]:
        m = (run.time >= t0) & (run.time < t0 + period)
        k = np.argmax(dis[m])
        env_t.append(run.time[m][k])
        env.append(dis[m][k])
        t0 += period
    measured = -np.polyfit(env_t, np.log(env), 1)[0]
    assert measured == pytest.approx(slow, rel=0.05)


def test_leader_consensus_tracks_accelerating_leader():
    n = 6
    b = np.zeros(n)
    b[0] = 2.0  # only agent 0 informed
    law = LeaderConsensus(gamma=2.0, b=b)
    rng = np.random.default_rng(9)
    leader = np.array([[1.0, -2.0], [0.5, 0.0], [0.0, 0.1]])  # q0, p0, a0
    # error dynamics e'' = -(L + B)(e + gamma e'): slowest rate from the eigenvalues of L + B
    mu = np.linalg.eigvalsh(path(n).laplacian() + np.diag(b))
    rate = min(-np.roots([1.0, law.gamma * m, m]).real.max() for m in mu)
    T = 250.0
    assert rate * T > 15
    run = simulate_ideal(
        law,
        rng.normal(size=(n, 2)) * 4,
        rng.normal(size=(n, 2)),
        topology=path(n),
        t_final=T,
        h=0.02,
        leader=leader,
        record_every=250,
    )
    err_q = np.linalg.norm(run.q - run.leader[:, None, :2], axis=2).max(axis=1)
    err_p = np.linalg.norm(run.p - run.leader[:, None, 2:4], axis=2).max(axis=1)
    assert err_q[0] > 1.0
    assert err_q[-1] < 1e-5 and err_p[-1] < 1e-5
    # the leader really moved along its parabola
    np.testing.assert_allclose(run.leader[-1, :2], [1 + 0.5 * T, -2 + 0.05 * T**2])


def test_consensus_on_schedule_switches_graphs():
    rng = np.random.default_rng(12)
    sched = SwitchingTopology([0.0, 5.0, 10.0], [path(5), cycle(5), complete(5)])
    q0, p0 = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    run = simulate_ideal(
        Consensus(1.0), q0, p0, topology=sched, t_final=40.0, h=0.01, record_every=50
    )
    one = simulate_ideal(
        Consensus(1.0), q0, p0, topology=path(5), t_final=5.0, h=0.01, record_every=50
    )
    np.testing.assert_allclose(run.q[:11], one.q, rtol=0, atol=1e-14)
    assert run.time.size == 4000 // 50 + 1 and consensus_disagreement(run.q[-1]) < 1e-6
    np.testing.assert_allclose(run.p[-1].mean(0), p0.mean(0), atol=1e-12)


# ----------------------------------------------------------------------------- formation
def hexagon(radius=4.0):
    ang = np.arange(6) * np.pi / 3
    return radius * np.stack([np.cos(ang), np.sin(ang)], 1)


def test_formation_converges_from_perturbed_shape():
    c = hexagon()
    law = Formation(c, k_f=1.0, k_v=1.0, detection_radius=2.0, safety_radius=0.5, k_d=0.5)
    rng = np.random.default_rng(13)
    q0 = c + [10.0, -3.0] + rng.uniform(-1.0, 1.0, c.shape)
    run = simulate_ideal(
        law, q0, rng.normal(size=c.shape), topology=cycle(6), t_final=40.0, h=0.01, record_every=100
    )
    err = formation_error(run.q, c)
    assert run.status == "success" and err[0] > 0.3 and err[-1] < 1e-6


def test_distance_formation_converges_on_rigid_graph():
    c = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]])
    law = Formation(
        c, k_f=0.2, k_v=1.0, detection_radius=1.5, safety_radius=0.5, k_d=0.5, distance_based=True
    )
    rng = np.random.default_rng(14)
    q0 = c @ np.array([[0.8, 0.6], [-0.6, 0.8]]) + rng.uniform(-0.4, 0.4, c.shape)
    run = simulate_ideal(
        law, q0, np.zeros_like(c), topology=complete(4), t_final=60.0, h=0.01, record_every=100
    )
    dq = np.linalg.norm(run.q[:, :, None] - run.q[:, None], axis=3)
    dc = np.linalg.norm(c[:, None] - c[None], axis=2)
    assert np.abs(dq[0] - dc).max() > 0.2 and np.abs(dq[-1] - dc).max() < 1e-6


def formation_energy(q, p, law, g):
    c = law.shape
    e = g.edges()
    V = pt.formation_potential(q[e[:, 0]], q[e[:, 1]], c[e[:, 0]] - c[e[:, 1]], law.k_f).sum()
    iu = np.triu_indices(q.shape[0], 1)
    V += (
        law.k_c
        * pt.collision_pair_potential(
            q[iu[0]], q[iu[1]], law.detection_radius, law.safety_radius
        ).sum()
    )
    return V + 0.5 * (p**2).sum()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), speed=st.floats(0.0, 3.0))
def test_bounded_energy_never_breaks_safety_radius(seed, speed):
    rng = np.random.default_rng(seed)
    c = np.array([[0.0, 0.0], [2.5, 0.0], [0.0, 2.5], [2.5, 2.5]])
    law = Formation(c, k_f=1.0, k_v=0.5, detection_radius=2.0, safety_radius=0.5, k_c=1.0, k_d=0.2)
    g = cycle(4)
    while True:  # start outside the detection radius of every pair
        q0 = rng.uniform(-3.0, 3.0, (4, 2))
        if min_distance(q0) > 2.0:
            break
    p0 = rng.normal(size=(4, 2)) * speed
    E0 = formation_energy(q0, p0, law, g)
    # energy is non-increasing, and k_c V_col(s) <= E, so every pair stays beyond s_min
    s_min = brentq(lambda s: law.k_c * pt.collision_s(s, 2.0, 0.5) - E0, 0.5 + 1e-12, 2.0)
    run = simulate_ideal(law, q0, p0, topology=g, t_final=6.0, h=0.002, record_every=5)
    assert run.status == "success"
    dmin = min_distance(run.q).min()
    assert dmin > law.safety_radius and dmin >= s_min * (1 - 1e-6)


def test_collision_flagged_at_and_below_safety_radius():
    law = Formation(np.array([[0.0, 0.0], [3.0, 0.0]]), detection_radius=2.0, safety_radius=0.5)
    g = path(2)
    out = np.empty((2, 2))
    for gap, expect in [(0.5, 0), (0.3, 0), (0.0, 0), (0.5000001, -1)]:
        q = np.array([[0.0, 0.0], [gap, 0.0]])
        status = formation_accel(0.0, q, np.zeros((2, 2)), law.pack(), *g.csr(), np.zeros(6), out)
        assert status == expect
        if expect < 0:
            assert out[0, 0] < -1e3  # huge repulsion just outside r_s
    # a fast head-on run with a coarse step ends in a reported collision, not silently
    q0, p0 = [[0.0, 0.0], [2.5, 0.0]], [[30.0, 0.0], [-30.0, 0.0]]
    kw = dict(topology=g, t_final=1.0, h=0.05)
    run = simulate_ideal(law, q0, p0, throw=False, **kw)
    assert run.status == "collision" and run.agent in (0, 1) and run.t_end < 1.0
    assert f"t = {run.t_end:.6g} s" in run.message and f"agent {run.agent}" in run.message
    with pytest.raises(SimulationError, match="ideal agents collided") as info:
        simulate_ideal(law, q0, p0, **kw)
    assert info.value.time == run.t_end and info.value.agent == run.agent
    # coincident flocking agents are flagged too
    q = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 0.0]])
    assert (
        flocking_alpha_accel(
            0.0,
            q,
            np.zeros((3, 2)),
            P.pack(),
            *proximity_neighbors(q, P.r),
            np.zeros(6),
            np.empty((3, 2)),
        )
        == 0
    )


# ----------------------------------------------------------------------------- compiled vs plain
@pytest.mark.parametrize(
    "case", ["alg1", "alg2", "alg3", "fixed", "consensus", "leader", "formation"]
)
def test_compiled_and_plain_python_agree(case):
    rng = np.random.default_rng(20)
    q0 = grid(3, 2, 5.0, 1.0, rng)
    p0 = rng.normal(size=q0.shape)
    b = np.array([1.0, 0, 0, 0, 0, 0.5])
    laws = {
        "alg1": (FlockingAlgorithm1(P), PROX),
        "alg2": (FlockingAlgorithm2(P), PROX),
        "alg3": (
            FlockingAlgorithm3(
                P,
                sphere_centres=[[20.0, 3.0]],
                sphere_radii=[3.0],
                wall_points=[[0.0, -4.0]],
                wall_normals=[[0.0, 1.0]],
            ),
            PROX,
        ),
        "fixed": (FixedGraphFlocking(P, navigation=True), cycle(6)),
        "consensus": (Consensus(1.0), random_connected(6, 0.3, 2)),
        "leader": (LeaderConsensus(1.0, b), path(6)),
        "formation": (Formation(hexagon(), detection_radius=2.0, safety_radius=0.5), cycle(6)),
    }
    law, top = laws[case]
    kw = dict(topology=top, t_final=0.5, h=0.01, leader=[[3.0, 1.0], [0.5, 0.2]])
    a = simulate_ideal(law, q0, p0, compiled=True, **kw)
    b_ = simulate_ideal(law, q0, p0, compiled=False, **kw)
    assert a.status == b_.status == "success"
    np.testing.assert_allclose(a.q, b_.q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.p, b_.p, rtol=1e-12, atol=1e-12)
    assert np.abs(a.p[-1] - p0).max() > 1e-3  # the law acted


# ----------------------------------------------------------------------------- bad input
def test_bad_inputs():
    q0 = np.zeros((4, 2)) + np.arange(4)[:, None] * 3.0
    p0 = np.zeros((4, 2))
    disc = FixedTopology(np.kron(np.eye(2), [[0.0, 1.0], [1.0, 0.0]]))
    with pytest.raises(ValidationError, match="spanning tree"):
        simulate_ideal(Consensus(1.0), q0, p0, topology=disc, t_final=1.0, h=0.1)
    with pytest.raises(ValidationError, match="informed"):
        LeaderConsensus(1.0, np.zeros(4))
    with pytest.raises(ValidationError, match="unreached"):
        simulate_ideal(
            LeaderConsensus(1.0, [1.0, 0, 0, 0]), q0, p0, topology=disc, t_final=1.0, h=0.1
        )
    with pytest.raises(ValidationError):
        FlockingParams(r=-1.0)
    with pytest.raises(ValidationError):
        FlockingParams(d=10.0, r=8.4)
    with pytest.raises(ShapeError):
        simulate_ideal(Consensus(1.0), q0, np.zeros((3, 2)), topology=path(4), t_final=1.0, h=0.1)
    with pytest.raises(ShapeError):
        simulate_ideal(Consensus(1.0), q0, p0, topology=path(5), t_final=1.0, h=0.1)
    with pytest.raises(ShapeError):
        simulate_ideal(
            Consensus(1.0), np.zeros((4, 4)), np.zeros((4, 4)), topology=path(4), t_final=1.0, h=0.1
        )
    with pytest.raises(ValidationError, match="obstacle 0"):
        simulate_ideal(
            FlockingAlgorithm3(P, sphere_centres=[[3.0, 3.5]], sphere_radii=[1.0]),
            q0,
            p0,
            topology=PROX,
            t_final=1.0,
            h=0.1,
        )
    with pytest.raises(ValidationError, match="wall"):
        simulate_ideal(
            FlockingAlgorithm3(P, wall_points=[[5.0, 0.0]], wall_normals=[[-1.0, 0]]),
            q0,
            p0,
            topology=PROX,
            t_final=1.0,
            h=0.1,
        )
    with pytest.raises(ParameterTypeError):
        simulate_ideal(FlockingAlgorithm1(P), q0, p0, topology=path(4), t_final=1.0, h=0.1)
    with pytest.raises(ValidationError, match="radius"):
        simulate_ideal(
            FlockingAlgorithm1(P), q0, p0, topology=ProximityTopology(5.0), t_final=1.0, h=0.1
        )
    with pytest.raises(ValidationError, match="multiple"):
        simulate_ideal(Consensus(1.0), q0, p0, topology=path(4), t_final=1.05, h=0.1)
    with pytest.raises(ValidationError):
        simulate_ideal(Consensus(1.0), q0 * np.nan, p0, topology=path(4), t_final=1.0, h=0.1)
    with pytest.raises(ValidationError, match="safety_radius"):
        simulate_ideal(
            Formation(hexagon()[:4], detection_radius=2.0, safety_radius=0.5),
            np.zeros((4, 2)) + [[0, 0], [0.2, 0], [5, 0], [9, 0]],
            p0,
            topology=cycle(4),
            t_final=1.0,
            h=0.1,
        )
    with pytest.raises(ValidationError, match="smallest desired distance"):
        Formation(hexagon(), detection_radius=5.0, safety_radius=0.5)
    with pytest.raises(ValidationError):
        Formation(hexagon(), detection_radius=0.4, safety_radius=0.5)
    with pytest.raises(ValidationError):
        FixedGraphFlocking(P).validate(q0, p0, disc)
    with pytest.raises(ValidationError):
        Consensus(0.0)


def test_simulate_ideal_in_pieces_reports_progress_and_joins_exactly():
    # the run is cut into compiled pieces of whole recording blocks; the pieces depend on
    # record_every, the integration must not: states at common times agree bit for bit
    rng = np.random.default_rng(11)
    q0, p0 = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    calls = []
    kw = dict(topology=cycle(5), t_final=60.0, h=0.002)
    a = simulate_ideal(
        Consensus(1.0), q0, p0, record_every=7, progress=lambda d, t: calls.append((d, t)), **kw
    )
    b = simulate_ideal(Consensus(1.0), q0, p0, record_every=1, **kw)
    n_steps = 30_000
    assert len(calls) > 1 and calls[-1] == (n_steps, n_steps)
    assert all(d1 < d2 for (d1, _), (d2, _) in zip(calls, calls[1:]))
    assert a.time.size == n_steps // 7 + 1
    np.testing.assert_array_equal(a.q, b.q[::7])
    np.testing.assert_array_equal(a.p, b.p[::7])
    np.testing.assert_allclose(a.time, b.time[::7], rtol=0, atol=1e-9)
