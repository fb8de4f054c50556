"""networkx graphs in and out of the topology classes, and optional imports.

Convention under test: ``a_ij > 0`` (agent i listens to agent j) is the networkx
``DiGraph`` edge ``j -> i``, so ``networkx.to_numpy_array(G) == adjacency.T``.
"""

import subprocess
import sys

import networkx as nx
import numpy as np
import pytest

from l1coord.errors import OptionalDependencyError, ParameterTypeError, ValidationError
from l1coord.graphs import (
    FixedTopology,
    ProximityTopology,
    SwitchingTopology,
    cycle,
    from_networkx,
    random_connected,
    to_networkx,
)
from l1coord.lti import StateSpace


def _random_digraph(seed: int, n: int = 7) -> FixedTopology:
    rng = np.random.default_rng(seed)
    A = rng.uniform(0.5, 3.0, (n, n)) * (rng.random((n, n)) < 0.4)
    np.fill_diagonal(A, 0.0)
    return FixedTopology(A)


@pytest.mark.parametrize("seed", range(4))
def test_directed_round_trip_and_edge_direction(seed):
    g = _random_digraph(seed)
    G = g.to_networkx()
    assert isinstance(G, nx.DiGraph)
    # every edge j -> i carries a_ij: information flows from j to i
    for j, i, w in G.edges(data="weight"):
        assert g.adjacency[i, j] == w
    assert G.number_of_edges() == np.count_nonzero(g.adjacency)
    np.testing.assert_array_equal(nx.to_numpy_array(G, nodelist=range(g.n)), g.adjacency.T)
    back = FixedTopology.from_networkx(G)
    np.testing.assert_array_equal(back.adjacency, g.adjacency)
    # the agents i listens to are its networkx predecessors
    for i in range(g.n):
        assert sorted(G.predecessors(i)) == g.in_neighbors(i).tolist()


def test_connectivity_agrees_with_networkx():
    for seed in range(12):
        g = _random_digraph(seed, n=6)
        G = to_networkx(g)
        assert g.is_connected() == nx.is_strongly_connected(G)
        # a spanning tree of information flow: some root reaches every node along edges
        roots = [r for r in G if len(nx.descendants(G, r)) == g.n - 1]
        assert g.has_spanning_tree() == bool(roots)
        for r in range(g.n):
            reached = sorted(nx.descendants(G, r) | {r})
            assert np.flatnonzero(g.reachable_from([r])).tolist() == reached


def test_undirected_graphs_and_labels():
    g = random_connected(9, 0.3, seed=2)
    G = to_networkx(g, nodelist=[f"agent{k}" for k in range(9)])
    assert isinstance(G, nx.Graph) and not G.is_directed()
    assert nx.is_connected(G) and G.number_of_edges() == len(g.edges())
    back = from_networkx(G, nodelist=[f"agent{k}" for k in range(9)])
    np.testing.assert_array_equal(back.adjacency, g.adjacency)
    np.testing.assert_allclose(g.laplacian(), nx.laplacian_matrix(G).toarray())
    Gd = to_networkx(g, directed=True)
    assert Gd.number_of_edges() == 2 * G.number_of_edges()
    with pytest.raises(ValidationError, match="'directed'"):
        to_networkx(_random_digraph(0), directed=False)
    with pytest.raises(ValidationError, match="'nodelist'"):
        to_networkx(g, nodelist=[0, 1])


def test_switching_and_proximity_topologies():
    path = nx.DiGraph([(0, 1), (1, 2)])  # 0 -> 1 -> 2: agent 1 listens to 0, 2 to 1
    sw = SwitchingTopology([0.0, 1.0], [path, cycle(3)])
    assert sw.graphs[0].in_neighbors(2).tolist() == [1]
    assert sw.graphs[0].in_neighbors(0).tolist() == []
    assert sorted(to_networkx(sw, t=0.5).edges) == [(0, 1), (1, 2)]
    assert isinstance(to_networkx(sw, t=2.0), nx.Graph)
    q = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]])
    G = to_networkx(ProximityTopology(1.5), q=q)
    assert sorted(G.edges) == [(0, 1)]
    with pytest.raises(ParameterTypeError, match="'graphs'"):
        SwitchingTopology([0.0], [np.eye(2)])
    with pytest.raises(ParameterTypeError, match="'topology'"):
        to_networkx(np.zeros((2, 2)))


def test_missing_optional_packages_name_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "networkx", None)  # import networkx -> ImportError
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(OptionalDependencyError, match=r"l1coord\[graphs\]") as info:
        cycle(3).to_networkx()
    assert isinstance(info.value, ImportError)
    with pytest.raises(OptionalDependencyError, match=r"l1coord\[control\]"):
        StateSpace([[-1.0]], [[1.0]], [[1.0]]).to_control()
    # the rest of the library works without them
    assert cycle(3).laplacian().trace() == 6.0
    assert StateSpace([[-1.0]], [[1.0]], [[1.0]]).to_scipy().A.tolist() == [[-1.0]]


def test_optional_packages_not_imported_by_the_library():
    code = (
        "import sys; import l1coord.graphs, l1coord.lti, l1coord.l1, l1coord.filters, "
        "l1coord.scenarios; "
        "print(sorted(m for m in ('networkx', 'control') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]"
