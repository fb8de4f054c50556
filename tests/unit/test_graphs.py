"""Graphs: conventions, Laplacians, connectivity, factories, CSR export, validation."""

import networkx as nx
import numpy as np
import pytest

from l1coord.errors import ParameterTypeError, ShapeError, ValidationError
from l1coord.graphs import (
    FixedTopology,
    ProximityTopology,
    SwitchingTopology,
    complete,
    cycle,
    from_networkx,
    path,
    random_connected,
    star,
)


def test_laplacian_rows_sum_to_zero_and_use_in_neighbours():
    rng = np.random.default_rng(3)
    A = rng.uniform(0, 2, (6, 6)) * (rng.random((6, 6)) < 0.5)
    np.fill_diagonal(A, 0)
    g = FixedTopology(A)
    L = g.laplacian()
    np.testing.assert_allclose(L.sum(axis=1), 0.0, atol=1e-14)
    x = rng.normal(size=6)
    # (L x)_i = sum_j a_ij (x_i - x_j): row i uses the agents i listens to
    expected = np.array([sum(A[i, j] * (x[i] - x[j]) for j in range(6)) for i in range(6)])
    np.testing.assert_allclose(L @ x, expected, atol=1e-13)


def test_direction_convention_i_listens_to_j():
    A = np.zeros((3, 3))
    A[1, 0] = 1.0  # agent 1 listens to agent 0
    g = FixedTopology(A)
    assert g.in_neighbors(1).tolist() == [0]
    assert g.in_neighbors(0).tolist() == []
    L = g.laplacian()
    assert L[1].tolist() == [-1.0, 1.0, 0.0]
    assert L[0].tolist() == [0.0, 0.0, 0.0]
    indptr, indices, weights = g.csr()
    assert indptr.tolist() == [0, 0, 1, 1]
    assert indices.tolist() == [0] and weights.tolist() == [1.0]
    # information flows 0 -> 1 only
    assert g.reachable_from([0]).tolist() == [True, True, False]
    assert g.reachable_from([1]).tolist() == [False, True, False]


def test_networkx_edge_j_to_i_means_i_listens_to_j():
    G = nx.DiGraph()
    G.add_nodes_from(["a", "b", "c"])
    G.add_edge("a", "b", weight=2.5)  # information flows from a to b: b listens to a
    G.add_edge("c", "b", weight=1.0)
    g = from_networkx(G)
    assert g.adjacency[1, 0] == 2.5 and g.adjacency[0, 1] == 0.0
    assert g.in_neighbors(1).tolist() == [0, 2]
    # networkx's own DiGraph Laplacian is the out-degree one of the transposed matrix
    A_nx = nx.to_numpy_array(G, nodelist=["a", "b", "c"])
    np.testing.assert_array_equal(g.adjacency, A_nx.T)
    L_out = nx.laplacian_matrix(G, nodelist=["a", "b", "c"]).toarray()
    assert not np.allclose(g.laplacian(), L_out)
    np.testing.assert_allclose(g.laplacian(), np.diag(A_nx.sum(axis=0)) - A_nx.T)
    assert from_networkx(G, weight=None).adjacency[1, 0] == 1.0


def test_networkx_undirected_and_nodelist():
    G = nx.path_graph(4)
    g = from_networkx(G, nodelist=[3, 2, 1, 0])
    np.testing.assert_array_equal(g.adjacency, path(4).adjacency)  # reversed path is a path
    np.testing.assert_allclose(
        g.laplacian(), nx.laplacian_matrix(G, nodelist=[3, 2, 1, 0]).toarray()
    )
    with pytest.raises(ValidationError):
        from_networkx(G, nodelist=[0, 1, 2])
    with pytest.raises(ParameterTypeError):
        from_networkx(np.eye(3))


@pytest.mark.parametrize("n", [3, 5, 12])
def test_factories_against_networkx(n):
    pairs = [
        (cycle(n), nx.cycle_graph(n)),
        (path(n), nx.path_graph(n)),
        (star(n), nx.star_graph(n - 1)),
        (complete(n), nx.complete_graph(n)),
    ]
    for ours, ref in pairs:
        np.testing.assert_array_equal(ours.adjacency, nx.to_numpy_array(ref, nodelist=range(n)))
        assert ours.is_connected() and not ours.is_directed
        # lambda_2 against networkx's independent computation
        assert ours.algebraic_connectivity() == pytest.approx(
            nx.algebraic_connectivity(ref, method="tracemin_lu", tol=1e-12), rel=1e-6
        )


def test_cycle_lambda2_closed_form_and_directed_cycle():
    n = 10
    assert cycle(n).algebraic_connectivity() == pytest.approx(2 - 2 * np.cos(2 * np.pi / n))
    dc = cycle(n, directed=True)
    assert dc.is_directed and dc.is_connected()
    assert dc.in_neighbors(0).tolist() == [n - 1] and dc.in_neighbors(3).tolist() == [2]
    with pytest.raises(ValidationError, match="directed"):
        dc.algebraic_connectivity()
    assert dc.symmetrized().algebraic_connectivity() == pytest.approx(
        0.5 * (2 - 2 * np.cos(2 * np.pi / n))
    )


def test_connectivity_strong_versus_spanning_tree():
    A = np.zeros((3, 3))
    A[1, 0] = A[2, 1] = 1.0  # chain 0 -> 1 -> 2
    g = FixedTopology(A)
    assert not g.is_connected()  # not strongly connected
    assert g.has_spanning_tree()  # but 0 reaches everyone
    B = np.zeros((3, 3))
    B[1, 0] = B[1, 2] = 1.0  # two roots 0 and 2
    assert not FixedTopology(B).has_spanning_tree()
    disc = FixedTopology(np.kron(np.eye(2), np.ones((2, 2)) - np.eye(2)))
    assert not disc.is_connected() and not disc.has_spanning_tree()
    assert disc.algebraic_connectivity() == pytest.approx(0.0, abs=1e-12)


def test_random_connected_seeded_and_connected():
    for seed in range(20):
        g = random_connected(15, 0.05, seed)
        assert g.is_connected() and not g.is_directed
    np.testing.assert_array_equal(
        random_connected(30, 0.2, 7).adjacency, random_connected(30, 0.2, 7).adjacency
    )
    assert not np.array_equal(
        random_connected(30, 0.2, 7).adjacency, random_connected(30, 0.2, 8).adjacency
    )
    with pytest.raises(ValidationError):
        random_connected(5, 1.5, 0)


def test_csr_export_matches_adjacency():
    g = random_connected(12, 0.3, 1)
    A = g.adjacency * np.arange(1, 13)[None, :]  # weighted, not symmetric
    g = FixedTopology(A)
    indptr, indices, weights = g.csr()
    assert indptr.dtype == np.int64 and indices.dtype == np.int64 and weights.dtype == np.float64
    dense = np.zeros_like(A)
    for i in range(12):
        row = indices[indptr[i] : indptr[i + 1]]
        assert np.all(np.diff(row) > 0)
        dense[i, row] = weights[indptr[i] : indptr[i + 1]]
    np.testing.assert_array_equal(dense, A)


def test_proximity_graph_and_schedule():
    q = np.array([[0.0, 0.0], [1.0, 0.0], [2.4, 0.0]])
    g = ProximityTopology(1.5).at(q=q)
    assert g.adjacency.tolist() == [[0, 1, 0], [1, 0, 1], [0, 1, 0]]
    assert ProximityTopology(1.0).at(q=q).adjacency[0, 1] == 0  # strict: distance 1 not < 1
    sched = SwitchingTopology([0.0, 1.0], [path(3), complete(3)])
    assert sched.at(0.5) is sched.graphs[0] and sched.at(1.0) is sched.graphs[1]
    assert sched.at(7.0) is sched.graphs[1]
    with pytest.raises(ValidationError):
        SwitchingTopology([0.0, 0.0], [path(3), complete(3)])
    with pytest.raises(ValidationError):
        SwitchingTopology([0.0, 1.0], [path(3), complete(4)])
    with pytest.raises(ValidationError):
        ProximityTopology(0.0)


@pytest.mark.parametrize(
    "bad, err",
    [
        (np.ones((2, 3)), ShapeError),
        (np.zeros((0, 0)), ValidationError),
        ([[0, -1], [1, 0]], ValidationError),
        ([[1, 1], [1, 0]], ValidationError),
        ([[0, np.nan], [1, 0]], ValidationError),
    ],
)
def test_bad_adjacency(bad, err):
    with pytest.raises(err):
        FixedTopology(bad)


def test_bad_factory_sizes():
    for f in (cycle, path, star, complete):
        with pytest.raises(ValidationError):
            f(0)


@pytest.mark.parametrize("k0", [0, 1, 299, 300, 301, 750, 2000])
def test_a_schedule_from_a_later_step_switches_at_the_same_steps(k0):
    """A loop started at step k0 (a resumed run) sees, at its step m, the graph the whole
    run has at step k0 + m: its segments are the run's from k0 on, moved by k0."""
    from l1coord.cooperative import Consensus
    from l1coord.sim.driver import topology_from_step, topology_segments

    h, n_steps = 1e-3, 2500
    graphs = [cycle(5), path(5), complete(5), cycle(5)]
    sched = SwitchingTopology(times=[0.0, 0.3, 0.75, 1.2], graphs=graphs)
    law = Consensus(gamma=1.0)
    later = topology_from_step(sched, k0, h)
    assert later.times[0] == 0.0
    for m in range(0, n_steps - k0, 7):  # (between steps: no float tie at a switch)
        assert later.at((m + 0.5) * h) is sched.at((k0 + m + 0.5) * h), m
    whole = [
        (max(a, k0) - k0, b - k0, csr)
        for a, b, csr in topology_segments(law, sched, n_steps, h)
        if b > k0
    ]
    mine = topology_segments(law, later, n_steps - k0, h)
    assert [(a, b) for a, b, _ in mine] == [(a, b) for a, b, _ in whole]
    for (_, _, x), (_, _, y) in zip(mine, whole):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)
    # a fixed graph is its own schedule from any step
    fixed = cycle(5)
    assert topology_from_step(fixed, k0, h) is fixed
    with pytest.raises(ValidationError, match="k0"):
        topology_from_step(sched, -1, h)
