"""The threaded ideal-network integrator of the proximity flocking laws: its neighbour search,
its kernels and its runs equal the serial ones bit for bit, whatever the number of threads."""

from __future__ import annotations

import subprocess
import sys

import numba
import numpy as np
import pytest
from _csr import with_room

from l1coord.cooperative import (
    Consensus,
    FlockingAlgorithm1,
    FlockingAlgorithm2,
    FlockingAlgorithm3,
    proximity_neighbors,
    simulate_ideal,
)
from l1coord.cooperative.flocking import (
    flocking_alpha_symmetric_accel,
    flocking_alpha_threaded_accel,
    flocking_beta_symmetric_accel,
    flocking_beta_threaded_accel,
    flocking_gamma_symmetric_accel,
    flocking_gamma_threaded_accel,
)
from l1coord.cooperative.neighbors import (
    cell_list_work_size,
    parallel_parts,
    proximity_auto,
    proximity_auto_parallel,
)
from l1coord.errors import ParameterTypeError, ValidationError
from l1coord.graphs import ProximityTopology, cycle
from l1coord.potentials import FlockingParams

P = FlockingParams()


def _search(fn, q, cap):
    n, dim = q.shape
    work = np.zeros(cell_list_work_size(n, dim), np.int64)
    indptr = np.zeros(n + 1, np.int64)
    indices = np.zeros(cap, np.int64)
    weights = np.zeros(cap)
    nnz = fn(q, P.r, work, indptr, indices, weights)
    kept = min(nnz, cap)
    return nnz, indptr, indices[:kept], weights[:kept]


def _flocks(dim, rng):
    # a jittered lattice (rows of 5-10), agents in random order, a clump whose rows do not
    # fit their part's share (the serial scan), agents too spread for the dense grid (the
    # hashed list), and a group below the cell list's crossover (the dense loop)
    n = {1: 900, 2: 900, 3: 1000}[dim]
    side = round(n ** (1.0 / dim))
    spacing = {1: 1.9, 2: 5.5, 3: 7.0}[dim]  # 6-10 neighbours
    axes = np.meshgrid(*[np.arange(side) * spacing] * dim, indexing="ij")
    lattice = np.stack([a.ravel() for a in axes], axis=1)
    lattice = lattice + rng.uniform(-1.0, 1.0, lattice.shape)
    clumped = lattice.copy()
    clumped[:70] = rng.uniform(-3.0, 0.0, (70, dim))  # 4,900 entries in the first part
    return {
        "lattice": lattice,
        "shuffled": rng.permutation(lattice),
        "clump": clumped,
        "spread": rng.uniform(0.0, 1e7, (400, dim)),
        "small": rng.uniform(0.0, 60.0, (20, dim)),
    }


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_threaded_search_gives_the_serial_search_arrays(dim):
    # plain Python (prange is range): the parts, the shares, the two-halved transpose and
    # every fallback give proximity_auto's arrays, and a graph that does not fit reports
    # its size with a complete indptr
    rng = np.random.default_rng(10 + dim)
    for name, q in _flocks(dim, rng).items():
        n = q.shape[0]
        ref = _search(proximity_auto, q, 16 * n)
        assert ref[0] <= 16 * n
        if name in ("lattice", "shuffled"):
            assert parallel_parts(n) >= 3 and ref[0] > 4 * n  # several parts, real rows
        got = _search(proximity_auto_parallel, q, 16 * n)
        assert got[0] == ref[0], name
        for a, b in zip(got[1:], ref[1:]):
            np.testing.assert_array_equal(a, b, err_msg=name)
        small = max(1, ref[0] // 2)
        nnz, indptr, _, _ = _search(proximity_auto_parallel, q, small)
        assert nnz == ref[0] > small or ref[0] == 0
        np.testing.assert_array_equal(indptr, ref[1], err_msg=name)


@pytest.mark.parametrize("dim", [2, 3])
def test_threaded_kernels_equal_the_symmetric_kernels_bitwise(dim):
    # every agent's sum from its own row gives the symmetric kernels' additions and
    # subtractions exactly: plain Python, with no room past the graph (the symmetric kernel
    # itself), room for small blocks (rows longer than a block: one entry at a time) and
    # for full ones, for Algorithms 1-3 (gains on the alpha terms, obstacles, leader)
    rng = np.random.default_rng(20 + dim)
    n = 800
    q = rng.uniform(0, 110 if dim == 2 else 36, (n, dim))
    q[:40] = rng.uniform(0, 3.0, (40, dim))  # rows of about 40 entries
    p = rng.normal(size=(n, dim))
    lead = rng.normal(size=3 * dim)
    law3 = FlockingAlgorithm3(
        P,
        sphere_centres=[[-2.5] * dim],
        sphere_radii=[2.0],
        wall_points=[[0.0] * (dim - 1) + [-3.0]],
        wall_normals=[[0.0] * (dim - 1) + [1.0]],
        c1_alpha=1.7,
        c2_alpha=0.6,
    )
    csr = proximity_neighbors(q, P.r)
    assert np.diff(csr[0]).max() > 35
    parts = parallel_parts(n)
    cases = [
        (flocking_alpha_threaded_accel, flocking_alpha_symmetric_accel, P.pack()),
        (flocking_gamma_threaded_accel, flocking_gamma_symmetric_accel, P.pack()),
        (flocking_beta_threaded_accel, flocking_beta_symmetric_accel, law3.pack()),
    ]
    for room in (0, parts * 70, parts * 1000):
        for threaded, symmetric, prm in cases:
            ref = np.empty((n, dim))
            assert symmetric(0.0, q, p, prm, *csr, lead, ref) == -1
            got = np.full((n, dim), np.nan)
            roomy = with_room(csr, room)
            assert threaded(0.0, q, p, prm, *roomy, lead, got) == -1
            np.testing.assert_array_equal(got, ref, err_msg=f"{threaded.__name__} {room}")
            np.testing.assert_array_equal(roomy[2][: csr[2].size], 1.0)  # weights kept
    # a coincident pair is flagged at the smaller index, in the clump and outside it, and
    # the first such agent when there are several
    for pairs in (((30, 12),), ((600, 450),), ((700, 650), (500, 20))):
        qc = q.copy()
        for a, b in pairs:
            qc[a] = qc[b]
        csr = proximity_neighbors(qc, P.r)
        out = np.empty((n, dim))
        expect = flocking_alpha_symmetric_accel(0.0, qc, p, P.pack(), *csr, lead, out)
        assert expect == min(min(pair) for pair in pairs)
        for room in (0, parts * 1000):
            roomy = with_room(csr, room)
            assert flocking_alpha_threaded_accel(0.0, qc, p, P.pack(), *roomy, lead, out) == expect


def _flock(n, seed):
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    q = g * 5.5 + rng.uniform(-1.0, 1.0, (n, 2))
    return rng.permutation(q), rng.normal(0.0, 0.5, (n, 2))


def test_threaded_integrator_equals_the_serial_one_bitwise_on_any_number_of_threads():
    # RK4 and Euler, one and two threads, 2-D and 3-D, through the compiled threaded module
    law = FlockingAlgorithm1(P)
    top = ProximityTopology(P.r)
    q2, p2 = _flock(2500, 1)
    q3 = np.concatenate([q2[:1200] / 2.0, np.random.default_rng(2).uniform(0, 6, (1200, 1))], 1)
    p3 = np.concatenate([p2[:1200], np.zeros((1200, 1))], 1)
    threads = numba.get_num_threads()
    try:
        for q, p in ((q2, p2), (q3, p3)):
            for method in ("rk4", "euler"):
                kw = dict(topology=top, t_final=0.03, h=0.01, method=method)
                ref = simulate_ideal(law, q, p, parallel=False, **kw)
                assert ref.status == "success" and not ref.attrs["parallel"]
                for n_threads in sorted({1, min(2, threads)}):
                    numba.set_num_threads(n_threads)
                    got = simulate_ideal(law, q, p, parallel=True, **kw)
                    assert got.attrs["parallel"]
                    np.testing.assert_array_equal(got.q, ref.q)
                    np.testing.assert_array_equal(got.p, ref.p)
    finally:
        numba.set_num_threads(threads)


_CACHED = """
import numpy as np
from l1coord.cooperative import FlockingAlgorithm1, simulate_ideal
from l1coord.cooperative.ideal import compiled_integrator
from l1coord.graphs import ProximityTopology
law = FlockingAlgorithm1()
rng = np.random.default_rng(4)
q = rng.uniform(0.0, 250.0, (2500, 2))
top = ProximityTopology(law.proximity_radius)
a = simulate_ideal(law, q, np.zeros_like(q), topology=top, t_final=0.02, h=0.01, parallel=True)
b = simulate_ideal(law, q, np.zeros_like(q), topology=top, t_final=0.02, h=0.01, parallel=False)
fn = compiled_integrator(law, threaded=True)
print(sum(fn.stats.cache_hits.values()), int(np.array_equal(a.q, b.q)))
"""


def test_threaded_integrator_loads_from_the_disk_cache_in_a_new_process():
    # every function of the threaded module is compiled with parallel=True, so Numba's
    # cache can load it (a parallel function under a serial cached one is what
    # numba/numba#8578 crashes on)
    runs = [
        subprocess.run([sys.executable, "-c", _CACHED], capture_output=True, text=True, timeout=900)
        for _ in range(2)
    ]
    for proc in runs:
        assert proc.returncode == 0, proc.stderr[-2000:]
    hits, same = map(int, runs[1].stdout.split())
    assert hits >= 1 and same == 1, runs[1].stdout


def test_parallel_is_chosen_by_size_and_refused_where_it_does_not_exist():
    q, p = _flock(30, 5)
    top = ProximityTopology(P.r)
    res = simulate_ideal(FlockingAlgorithm2(P), q, p, topology=top, t_final=0.02, h=0.01)
    assert res.attrs["parallel"] is False  # below THREADED_MIN_AGENTS
    with pytest.raises(ParameterTypeError, match="parallel"):
        simulate_ideal(FlockingAlgorithm2(P), q, p, topology=top, t_final=0.02, h=0.01, parallel=1)
    ring = cycle(6)
    with pytest.raises(ValidationError, match="'parallel'.*Consensus"):
        simulate_ideal(
            Consensus(1.0),
            np.zeros((6, 1)),
            np.zeros((6, 1)),
            topology=ring,
            t_final=0.02,
            h=0.01,
            parallel=True,
        )


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_a_nan_position_has_no_neighbours_in_every_search(dim):
    # the dense grid's box passes over a NaN coordinate (unless it is agent 0's: then the
    # hashed list, as for an infinite one); the agent gets no neighbours there, as in the
    # dense loop, instead of a cell index out of the grid.  (Public functions refuse such
    # positions; a diverging RK4 stage can reach the search with them.)
    from l1coord.cooperative import neighbors as nb

    def dense(q, radius, work, indptr, indices, weights):
        return nb.proximity_dense(q, radius, indptr, indices, weights)

    rng = np.random.default_rng(30 + dim)
    q = rng.uniform(0.0, 5.0 * 400 ** (1.0 / dim), (400, dim))
    for bad, value in ((0, np.nan), (7, np.nan), (399, np.nan), (12, np.inf)):
        qn = q.copy()
        qn[bad, dim - 1] = value
        ref = _search(dense, qn, 16 * 400)
        assert ref[1][bad + 1] == ref[1][bad] and 400 < ref[0] <= 16 * 400  # no neighbours
        for name in ("proximity_grid", "proximity_hashed", "proximity_auto"):
            for fn in (getattr(nb, name), nb._compiled(name)):
                got = _search(fn, qn, 16 * 400)
                assert got[0] == ref[0], name
                for a, b in zip(got[1:], ref[1:]):
                    np.testing.assert_array_equal(a, b, err_msg=f"{name} {bad}")
        got = _search(proximity_auto_parallel, qn, 16 * 400)
        for a, b in zip(got[1:], ref[1:]):
            np.testing.assert_array_equal(a, b)
