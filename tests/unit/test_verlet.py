"""The Verlet list of the ideal network (``ProximityTopology(skin=...)``): the graph it
finds at every evaluation is the disk graph searched from scratch, row by row."""

import numpy as np
import pytest

from l1coord.cooperative import FlockingAlgorithm2
from l1coord.cooperative.ideal import (
    VERLET_REBUILD,
    Network,
    VerletNetwork,
    _neighbours,
    network,
    verlet_graph,
)
from l1coord.cooperative.neighbors import proximity_dense
from l1coord.errors import ParameterTypeError, ValidationError
from l1coord.graphs import ProximityTopology


def _scratch(q, radius):
    n = q.shape[0]
    indptr = np.zeros(n + 1, np.int64)
    cap = n * n
    indices, weights = np.zeros(cap, np.int64), np.zeros(cap)
    nnz = proximity_dense(q, radius, indptr, indices, weights)
    return indptr, indices[:nnz]


@pytest.mark.parametrize("dim, n", [(2, 50), (3, 40)])
def test_verlet_graph_equals_the_search_from_scratch_at_every_evaluation(dim, n):
    # plain Python (the functions the compiled loops compile): a random walk with small
    # steps, which reuses the list, and jumps, which force rebuilds; agents are packed
    # tight enough that rows overflow the first buffers (their growth is exercised)
    law = FlockingAlgorithm2()
    r = law.proximity_radius
    skin = 0.3 * r
    rng = np.random.default_rng(dim)
    half = (1.2 if dim == 2 else 0.8) * r
    q = rng.uniform(-half, half, size=(n, dim))
    net = network(law, n, dim, skin=skin)
    assert isinstance(net, VerletNetwork)
    builds, sizes = [], []
    for step in range(60):
        big = step % 15 == 14
        q = q + rng.normal(scale=0.6 * r if big else 0.01 * r, size=q.shape)
        net = verlet_graph(net, q)
        builds.append(int(net.verlet[1]))
        indptr, indices = _scratch(q, r)
        sizes.append(int(indptr[-1]))
        np.testing.assert_array_equal(net.indptr, indptr)
        np.testing.assert_array_equal(net.indices[: indptr[-1]], indices)
        assert np.all(net.weights[: indptr[-1]] == 1.0)
        # the candidates' reference positions are within the rebuild distance
        moved = np.linalg.norm(q - net.qref, axis=1).max()
        assert moved <= VERLET_REBUILD * skin
    assert max(sizes) > 16 * n  # a graph outgrew the first buffer
    # the list was reused between the jumps and rebuilt after each of them
    assert 4 <= builds[-1] < len(builds) // 2
    assert all(b2 > b1 for b1, b2 in zip(builds[13::15], builds[14::15]))


def test_skin_zero_is_the_search_from_scratch_and_bad_skins_are_refused():
    law = FlockingAlgorithm2()
    net = network(law, 5, 2)
    assert type(net) is Network  # no list kept
    q = np.random.default_rng(1).uniform(-5, 5, size=(5, 2))
    net = _neighbours(net, q)
    np.testing.assert_array_equal(net.indptr, _scratch(q, law.proximity_radius)[0])
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValidationError, match="skin"):
            ProximityTopology(1.0, skin=bad)
    with pytest.raises(ParameterTypeError, match="skin"):
        ProximityTopology(1.0, skin="wide")
    assert ProximityTopology(2.0, skin=0.5).skin == 0.5


def test_a_loop_binds_the_verlet_search_only_for_a_topology_with_a_skin():
    from l1coord.cooperative.ideal import disk_graph, network_kernels

    law = FlockingAlgorithm2()
    assert network_kernels(law)["law_graph"].func is disk_graph
    assert network_kernels(law, 0.5)["law_graph"].func is verlet_graph


def test_a_network_whose_grown_list_was_not_kept_rebuilds():
    # a compiled chunk does not return a network whose buffers grew: the next chunk starts
    # from the network it was given, whose candidate buffer is the small one; it must not
    # read the grown list's row pointers into it
    law = FlockingAlgorithm2()
    n = 40
    r = law.proximity_radius
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.3 * r, 0.3 * r, size=(n, 2))  # everyone within range: the list grows
    net0 = network(law, n, 2, skin=0.2 * r)
    grown = verlet_graph(net0, q)
    assert grown.cand_idx.shape[0] > net0.cand_idx.shape[0]
    for net in (net0, grown):
        q2 = q + rng.normal(scale=1e-3 * r, size=q.shape)
        before = int(net.verlet[1])
        got = verlet_graph(net, q2)
        indptr, indices = _scratch(q2, r)
        np.testing.assert_array_equal(got.indptr, indptr)
        np.testing.assert_array_equal(got.indices[: indptr[-1]], indices)
        # the small network rebuilt; the grown one reused its list
        assert int(got.verlet[1]) == before + (1 if net is net0 else 0)


@pytest.mark.parametrize("skin", [0.0, 0.3])
def test_a_small_group_compiles_the_dense_search_and_runs_as_with_the_shared_one(skin):
    # below the cell list's crossover proximity_auto takes the dense loop: a module that
    # binds the dense loop alone must give the run of the one that calls the shared search
    from l1coord.cooperative.ideal import RK4, network_kernels, network_module
    from l1coord.cooperative.neighbors import CELL_LIST_CROSSOVER, _dense_search

    law = FlockingAlgorithm2()
    r = law.proximity_radius
    n = CELL_LIST_CROSSOVER - 1
    small = network_kernels(law, skin * r, n_agents=n)
    assert small["graph_search"].func is _dense_search
    for n_agents in (CELL_LIST_CROSSOVER, None):
        assert network_kernels(law, skin * r, n_agents=n_agents)["graph_search"].compiled
    shared = network_kernels(law, skin * r, n_agents=CELL_LIST_CROSSOVER)
    rng = np.random.default_rng(7)
    q0 = rng.uniform(-1.2 * r, 1.2 * r, size=(n, 2))
    p0 = rng.normal(scale=0.5, size=(n, 2))
    runs = []
    for kernels in (small, shared):
        q, p = q0.copy(), p0.copy()
        q_rec, p_rec = np.zeros((2, 21, n, 2))
        info = np.zeros(4, np.int64)
        net = network(law, n, 2, skin=skin * r)
        network_module(kernels).run(net, q, p, 0.02, 0, 200, RK4, 10, q_rec, p_rec, info)
        runs.append((q_rec, p_rec, info))
    assert runs[0][2][0] == 0 and runs[0][2][1] == 200  # ran every step
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    # the agents met: the graphs were not empty along the way
    d = np.linalg.norm(runs[0][0][:, :, None] - runs[0][0][:, None], axis=-1)
    assert ((d > 0) & (d < r)).any(axis=(1, 2)).all()
