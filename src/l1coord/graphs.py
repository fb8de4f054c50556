"""Communication topologies of a multi-agent network.

Convention (used everywhere in l1coord)
---------------------------------------
The adjacency entry ``a_ij > 0`` means **agent i listens to agent j**: agent i
receives the (ideal) state of agent j.  Row ``i`` of the Laplacian
``L = D - A``, ``D = diag(sum_j a_ij)``, therefore uses the *in-neighbours* of
``i`` (the agents it listens to), and a consensus law ``u = -L x`` moves agent
``i`` towards the agents it hears.  Undirected graphs are the symmetric case
``a_ij = a_ji``.  Self-loops are refused (they do not enter ``L``).

Three kinds of topology are provided (a small family of frozen dataclasses;
:data:`Topology` is their union):

* :class:`FixedTopology`: one weighted, possibly directed graph;
* :class:`ProximityTopology`: the disk graph ``a_ij = 1`` if
  ``0 < ||q_j - q_i|| < r`` (Olfati-Saber 2006, eq. (3)), recomputed from the
  positions; inside compiled loops the neighbour search of
  :mod:`l1coord.cooperative.neighbors` does this;
* :class:`SwitchingTopology`: a schedule of fixed graphs, graph ``k`` in force
  on ``[t_k, t_(k+1))``.

Kernels receive a graph as CSR arrays ``(indptr, indices, weights)``
(:meth:`FixedTopology.csr`): row ``i`` lists the agents that ``i`` listens to.

networkx interop
----------------
:func:`from_networkx` (also :meth:`FixedTopology.from_networkx`) and
:func:`to_networkx` (also :meth:`FixedTopology.to_networkx`) convert with the
convention that a networkx ``DiGraph`` edge ``j -> i`` means *information flows
from j to i*: agent ``i`` listens to agent ``j``, and ``a_ij`` is the edge weight.
So ``networkx.to_numpy_array(G)`` is the **transpose** of our adjacency, and
networkx's own ``laplacian_matrix`` of a ``DiGraph`` (an out-degree Laplacian)
is not our ``L``; l1coord never uses it.  An undirected ``Graph`` is the
symmetric case.  :class:`SwitchingTopology` also takes networkx graphs in its
schedule.  networkx is optional: it is imported only by these conversions
(``pip install 'l1coord[graphs]'``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
from numpy.typing import ArrayLike

from ._optional import require
from ._validate import as_array, as_vector, finite_float, positive, positive_int
from .errors import ParameterTypeError, ShapeError, ValidationError, describe

if TYPE_CHECKING:
    import networkx as nx

__all__ = [
    "FixedTopology",
    "ProximityTopology",
    "SwitchingTopology",
    "Topology",
    "laplacian_of",
    "from_networkx",
    "to_networkx",
    "cycle",
    "path",
    "star",
    "complete",
    "random_connected",
]


def laplacian_of(adjacency: np.ndarray) -> np.ndarray:
    """Laplacian ``L = D - A`` with ``D = diag(sum_j a_ij)`` (in-degree of each listener).

    Parameters
    ----------
    adjacency : (n, n) array_like
        ``a_ij > 0`` when agent i listens to agent j.

    Returns
    -------
    (n, n) ndarray
        Every row sums to zero; ``(L x)_i = sum_j a_ij (x_i - x_j)``.
    """
    A = np.asarray(adjacency, dtype=np.float64)
    return np.diag(A.sum(axis=1)) - A


@dataclass(frozen=True, eq=False)
class FixedTopology:
    """A fixed, weighted, possibly directed graph on ``n`` agents.

    Parameters
    ----------
    adjacency : (n, n) array_like
        ``a_ij >= 0``; ``a_ij > 0`` means agent i listens to agent j.  Zero
        diagonal (no self-loops), finite entries, ``n >= 1``.

    Notes
    -----
    Connectivity of a directed graph is *strong* connectivity (every agent
    reaches every other along information flow); :meth:`has_spanning_tree` is the
    weaker condition that one agent's information reaches all, which is what
    second-order consensus needs (Ren & Beard 2005).
    """

    adjacency: np.ndarray

    def __post_init__(self):
        A = as_array("adjacency", self.adjacency, ndim=2)
        if A.shape[0] != A.shape[1]:
            raise ShapeError(describe("adjacency", "a square (n, n) matrix", f"shape {A.shape}"))
        if A.shape[0] < 1:
            raise ValidationError(
                describe("adjacency", "at least one agent (n >= 1)", f"shape {A.shape}")
            )
        if np.any(A < 0):
            i, j = np.argwhere(A < 0)[0]
            raise ValidationError(
                describe("adjacency", "non-negative weights", f"a[{i},{j}] = {A[i, j]!r}")
            )
        if np.any(np.diag(A) != 0):
            i = int(np.flatnonzero(np.diag(A))[0])
            raise ValidationError(
                describe(
                    "adjacency", "a zero diagonal (no self-loops)", f"a[{i},{i}] = {A[i, i]!r}"
                )
            )
        object.__setattr__(self, "adjacency", A)

    # -- basic properties -------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of agents."""
        return int(self.adjacency.shape[0])

    @property
    def is_directed(self) -> bool:
        """True unless the adjacency matrix is exactly symmetric."""
        return not np.array_equal(self.adjacency, self.adjacency.T)

    @property
    def is_weighted(self) -> bool:
        """True when some nonzero weight differs from one."""
        A = self.adjacency
        return bool(np.any((A != 0) & (A != 1)))

    def at(self, t: float = 0.0, q: np.ndarray | None = None) -> FixedTopology:
        """The graph in force at time ``t`` (itself)."""
        return self

    def in_neighbors(self, i: int) -> np.ndarray:
        """Indices ``j`` with ``a_ij > 0`` (the agents that ``i`` listens to), ascending."""
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= i < self.n:
            raise ValidationError(describe("i", f"an agent index in [0, {self.n})", i))
        return np.flatnonzero(self.adjacency[i] > 0)

    def laplacian(self) -> np.ndarray:
        """``L = D - A``, row ``i`` built from the in-neighbours of ``i`` (see
        :func:`laplacian_of`)."""
        return laplacian_of(self.adjacency)

    def symmetrized(self) -> FixedTopology:
        """The undirected graph ``(A + A^T) / 2``."""
        return FixedTopology(0.5 * (self.adjacency + self.adjacency.T))

    # -- connectivity ----------------------------------------------------------------
    def _sparse(self):
        # csgraph edge (j -> i) for a_ij > 0: information flows from j to i.
        return scipy.sparse.csr_matrix(self.adjacency.T)

    def is_connected(self) -> bool:
        """Connected (undirected graph) or **strongly** connected (directed graph).

        A single agent counts as connected.
        """
        ncomp, _ = scipy.sparse.csgraph.connected_components(
            self._sparse(), directed=True, connection="strong"
        )
        return ncomp == 1

    def reachable_from(self, sources: int | ArrayLike) -> np.ndarray:
        """Boolean mask of agents reached by information starting at ``sources``.

        Information flows from ``j`` to ``i`` when ``a_ij > 0``; ``sources`` are
        reached by definition.
        """
        src = np.unique(np.asarray(sources, dtype=np.int64).ravel())
        if src.size and (src.min() < 0 or src.max() >= self.n):
            raise ValidationError(
                describe("sources", f"agent indices in [0, {self.n})", src.tolist())
            )
        reached = np.zeros(self.n, dtype=bool)
        reached[src] = True
        frontier = list(src)
        listens = self.adjacency > 0
        while frontier:
            j = frontier.pop()
            for i in np.flatnonzero(listens[:, j] & ~reached):
                reached[i] = True
                frontier.append(int(i))
        return reached

    def has_spanning_tree(self) -> bool:
        """True when some agent's information reaches every agent (a directed spanning tree).

        For an undirected graph this is the same as :meth:`is_connected`.
        """
        ncomp, labels = scipy.sparse.csgraph.connected_components(
            self._sparse(), directed=True, connection="strong"
        )
        if ncomp == 1:
            return True
        # A spanning tree exists iff exactly one strong component has no incoming
        # information from another component (the root component).
        A = self.adjacency > 0
        has_input = np.zeros(ncomp, dtype=bool)
        ii, jj = np.nonzero(A)
        cross = labels[ii] != labels[jj]
        has_input[labels[ii[cross]]] = True
        return int(np.count_nonzero(~has_input)) == 1

    def algebraic_connectivity(self) -> float:
        """``lambda_2``, the second-smallest eigenvalue of the symmetric Laplacian (Fiedler 1973).

        Positive exactly when the undirected graph is connected.  Defined only for
        undirected graphs; for a directed graph use ``self.symmetrized()`` (the
        mirror graph of Olfati-Saber & Murray 2004) explicitly.

        Raises
        ------
        ValidationError
            If the graph is directed or has a single agent.
        """
        if self.is_directed:
            raise ValidationError(
                describe(
                    "topology",
                    "an undirected (symmetric) graph",
                    "a directed graph",
                    hint="lambda_2 is defined here for symmetric Laplacians; call "
                    ".symmetrized().algebraic_connectivity() for the mirror graph",
                )
            )
        if self.n < 2:
            raise ValidationError(describe("topology", "at least 2 agents", f"n = {self.n}"))
        eig = np.linalg.eigvalsh(self.laplacian())
        return float(eig[1])

    # -- export ----------------------------------------------------------------------
    def csr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CSR arrays for kernels:
        ``(indptr int64 (n+1,), indices int64 (nnz,), weights float64 (nnz,))``.

        Row ``i`` (entries ``indptr[i]:indptr[i+1]``) lists, in ascending order, the
        agents ``j`` that agent ``i`` listens to, with ``weights = a_ij``.
        """
        A = self.adjacency
        mask = A > 0
        counts = mask.sum(axis=1)
        indptr = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        ii, jj = np.nonzero(mask)  # row-major: ascending j within each row
        return indptr, jj.astype(np.int64), A[ii, jj].astype(np.float64)

    # -- networkx ------------------------------------------------------------------
    @classmethod
    def from_networkx(
        cls,
        graph: nx.Graph,
        weight: str | None = "weight",
        nodelist: Sequence[Hashable] | None = None,
    ) -> FixedTopology:
        """The topology of a networkx graph; see :func:`from_networkx`."""
        return from_networkx(graph, weight=weight, nodelist=nodelist)

    def to_networkx(
        self,
        *,
        directed: bool | None = None,
        weight: str = "weight",
        nodelist: Sequence[Hashable] | None = None,
    ) -> nx.Graph:
        """This graph as a networkx graph; see :func:`to_networkx`."""
        return to_networkx(self, directed=directed, weight=weight, nodelist=nodelist)

    def edges(self) -> np.ndarray:
        """Unordered edges ``(i, j)``, ``i < j``, with ``a_ij > 0`` or ``a_ji > 0``; shape
        (m, 2)."""
        mask = np.triu((self.adjacency > 0) | (self.adjacency.T > 0), k=1)
        return np.argwhere(mask).astype(np.int64)


@dataclass(frozen=True, eq=False)
class ProximityTopology:
    """Disk (proximity) graph: agent i listens to every j with ``0 < ||q_j - q_i|| < radius``.

    Olfati-Saber (2006), eq. (3): ``N_i = {j : ||q_j - q_i|| < r}``, Euclidean
    distance (the flocking law's smooth weights use the sigma-norm on top of
    this set).  The graph is undirected and unweighted (``a_ij = 1``).

    Parameters
    ----------
    radius : float
        Interaction range ``r > 0``.
    skin : float
        How the compiled loops find the graph, not which graph they find: ``0`` (default)
        searches it from scratch at every evaluation; ``skin > 0`` keeps a Verlet list
        (Verlet, Phys. Rev. 159, 1967): the pairs closer than ``radius + skin`` at the
        last build, rebuilt once an agent has moved more than ``0.45 skin``, of which each
        evaluation keeps the candidates closer than ``radius``. The graph is the same, so
        the results are the same to the last bit, at less cost when the agents move little
        between builds (a skin of a tenth of ``radius`` for a flock), for more memory (the
        candidate list).
    """

    radius: float
    skin: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "radius", positive("radius", self.radius))
        skin = finite_float("skin", self.skin)
        if skin < 0.0:
            raise ValidationError(describe("skin", "a number >= 0", self.skin))
        object.__setattr__(self, "skin", skin)

    def at(self, t: float = 0.0, q: np.ndarray | None = None) -> FixedTopology:
        """The disk graph of positions ``q`` (shape ``(n, dim)``) as a :class:`FixedTopology`."""
        if q is None:
            raise ValidationError(
                describe(
                    "q",
                    "positions of shape (n, dim)",
                    None,
                    hint="a proximity graph needs positions",
                )
            )
        q = as_array("q", q, ndim=2)
        diff = q[:, None, :] - q[None, :, :]
        dist2 = np.einsum("ijk,ijk->ij", diff, diff)
        A = (dist2 < self.radius * self.radius).astype(np.float64)
        np.fill_diagonal(A, 0.0)
        return FixedTopology(A)


@dataclass(frozen=True, eq=False)
class SwitchingTopology:
    """A schedule of fixed graphs: ``graphs[k]`` is in force on ``[times[k], times[k+1])``.

    Parameters
    ----------
    times : (K,) array_like
        Strictly increasing switching times with ``times[0] == 0``; the last graph
        holds for all later times.
    graphs : sequence of FixedTopology or networkx graphs
        ``K`` graphs on the same number of agents (networkx graphs are converted by
        :func:`from_networkx` with its defaults).
    """

    times: np.ndarray
    graphs: tuple

    def __post_init__(self):
        times = as_vector("times", self.times)
        graphs = tuple(self.graphs) if isinstance(self.graphs, (list, tuple)) else None
        if graphs is not None:
            graphs = tuple(from_networkx(g) if _is_networkx(g) else g for g in graphs)
        if graphs is None or not graphs or not all(isinstance(g, FixedTopology) for g in graphs):
            raise ParameterTypeError(
                describe(
                    "graphs", "a non-empty sequence of FixedTopology", type(self.graphs).__name__
                )
            )
        if times.shape[0] != len(graphs):
            raise ShapeError(
                describe(
                    "times", f"{len(graphs)} switching times (one per graph)", f"{times.shape[0]}"
                )
            )
        if times[0] != 0.0:
            raise ValidationError(describe("times", "times[0] == 0", float(times[0])))
        if np.any(np.diff(times) <= 0):
            raise ValidationError(describe("times", "strictly increasing times", times.tolist()))
        ns = {g.n for g in graphs}
        if len(ns) != 1:
            raise ValidationError(
                describe("graphs", "graphs on the same number of agents", sorted(ns))
            )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "graphs", graphs)

    @property
    def n(self) -> int:
        """Number of agents."""
        return self.graphs[0].n

    def index_at(self, t: float) -> int:
        """Index ``k`` of the graph in force at ``t`` (``times[k] <= t < times[k+1]``)."""
        return int(max(np.searchsorted(self.times, float(t), side="right") - 1, 0))

    def at(self, t: float = 0.0, q: np.ndarray | None = None) -> FixedTopology:
        """The graph in force at time ``t``."""
        return self.graphs[self.index_at(t)]


Topology = FixedTopology | ProximityTopology | SwitchingTopology
"""Any of the three topology kinds."""


# -- conversion and factories -------------------------------------------------------------
def _is_networkx(obj) -> bool:
    """True for a networkx graph, recognised without importing networkx."""
    return any(k.__module__.split(".")[0] == "networkx" for k in type(obj).__mro__)


def from_networkx(
    graph: nx.Graph, weight: str | None = "weight", nodelist: Sequence[Hashable] | None = None
) -> FixedTopology:
    """Convert a networkx graph, edge ``j -> i`` meaning *information flows from j to i*.

    For a ``DiGraph`` an edge ``(j, i)`` (from ``j`` to ``i``) gives ``a_ij = w``:
    agent ``i`` listens to agent ``j``.  An undirected ``Graph`` gives a symmetric
    adjacency.  The result's adjacency is ``networkx.to_numpy_array(graph).T``.

    Parameters
    ----------
    graph : networkx.Graph or networkx.DiGraph
        A simple graph (no multigraph), without self-loops, with non-negative weights.
    weight : str or None
        Edge attribute holding the weight; ``None`` (or a missing attribute) gives 1.
    nodelist : sequence, optional
        Node order (agent ``k`` is ``nodelist[k]``); default ``list(graph.nodes)``.

    Raises
    ------
    ParameterTypeError
        For an object that is not a simple networkx graph.
    OptionalDependencyError
        When networkx is not installed (``pip install 'l1coord[graphs]'``).
    """
    if not _is_networkx(graph):
        raise ParameterTypeError(
            describe("graph", "a networkx Graph or DiGraph", type(graph).__name__)
        )
    nx = require("networkx", "from_networkx")
    if not isinstance(graph, nx.Graph):
        raise ParameterTypeError(
            describe("graph", "a networkx Graph or DiGraph", type(graph).__name__)
        )
    if graph.is_multigraph():
        raise ParameterTypeError(
            describe("graph", "a simple Graph or DiGraph (no multigraph)", type(graph).__name__)
        )
    nodes = list(graph.nodes) if nodelist is None else list(nodelist)
    if len(set(nodes)) != len(nodes) or set(nodes) != set(graph.nodes):
        raise ValidationError(describe("nodelist", "every node of the graph exactly once", nodes))
    index = {v: k for k, v in enumerate(nodes)}
    A = np.zeros((len(nodes), len(nodes)))
    for u, v, data in graph.edges(data=True):
        w = 1.0 if weight is None else data.get(weight, 1.0)
        j, i = index[u], index[v]  # edge u -> v: v listens to u
        A[i, j] = w
        if not graph.is_directed():
            A[j, i] = w
    return FixedTopology(A)


def to_networkx(
    topology: Topology,
    *,
    directed: bool | None = None,
    weight: str = "weight",
    nodelist: Sequence[Hashable] | None = None,
    t: float = 0.0,
    q: ArrayLike | None = None,
) -> nx.Graph:
    """Convert a topology to a networkx graph, ``a_ij > 0`` giving the edge ``j -> i``.

    The inverse of :func:`from_networkx`: agent ``i`` listening to agent ``j`` with
    weight ``a_ij`` is the ``DiGraph`` edge ``(j, i)`` with ``graph[j][i][weight] =
    a_ij``, i.e. ``networkx.to_numpy_array(graph) == adjacency.T``.

    Parameters
    ----------
    topology : FixedTopology, SwitchingTopology or ProximityTopology
        Switching and proximity topologies are converted at time ``t`` (and positions
        ``q``, which a proximity graph needs), through their ``at(t, q)``.
    directed : bool, optional
        ``True`` gives a ``DiGraph``, ``False`` a ``Graph`` (only for a symmetric
        adjacency); default: a ``Graph`` when the adjacency is symmetric, else a
        ``DiGraph``.
    weight : str
        Edge attribute that receives ``a_ij``.
    nodelist : sequence, optional
        Node labels (agent ``k`` becomes ``nodelist[k]``); default ``0 .. n-1``.
    t : float, optional
        Time for a switching topology.
    q : (n, dim) array_like, optional
        Positions for a proximity topology.

    Raises
    ------
    ValidationError
        ``directed=False`` for a directed topology, or a bad ``nodelist``.
    OptionalDependencyError
        When networkx is not installed (``pip install 'l1coord[graphs]'``).
    """
    if not isinstance(topology, (FixedTopology, ProximityTopology, SwitchingTopology)):
        raise ParameterTypeError(
            describe(
                "topology",
                "a FixedTopology, SwitchingTopology or ProximityTopology",
                type(topology).__name__,
            )
        )
    g = topology.at(t, q)
    if directed is None:
        directed = g.is_directed
    elif not isinstance(directed, (bool, np.bool_)):
        raise ParameterTypeError(describe("directed", "True, False or None", directed))
    if not directed and g.is_directed:
        raise ValidationError(
            describe(
                "directed",
                "True (the adjacency is not symmetric)",
                directed,
                hint="use .symmetrized() for the mirror graph",
            )
        )
    nodes = list(range(g.n)) if nodelist is None else list(nodelist)
    if len(nodes) != g.n or len(set(nodes)) != g.n:
        raise ValidationError(describe("nodelist", f"{g.n} distinct node labels", nodes))
    nx = require("networkx", "to_networkx")
    graph = nx.DiGraph() if directed else nx.Graph()
    graph.add_nodes_from(nodes)
    A = g.adjacency
    for i, j in zip(*np.nonzero(A > 0)):
        graph.add_edge(nodes[j], nodes[i], **{weight: float(A[i, j])})  # j -> i
    return graph


def _undirected(n: int, pairs) -> FixedTopology:
    A = np.zeros((n, n))
    for i, j in pairs:
        A[i, j] = A[j, i] = 1.0
    return FixedTopology(A)


def cycle(n: int, directed: bool = False) -> FixedTopology:
    """Cycle graph ``0 - 1 - ... - (n-1) - 0``.

    With ``directed=True`` agent ``i`` listens only to agent ``i - 1 (mod n)``.
    ``n = 1`` has no edge, ``n = 2`` a single edge.
    """
    n = positive_int("n", n)
    if directed:
        A = np.zeros((n, n))
        if n > 1:
            A[np.arange(n), (np.arange(n) - 1) % n] = 1.0
        return FixedTopology(A)
    return _undirected(n, {tuple(sorted((i, (i + 1) % n))) for i in range(n) if n > 1})


def path(n: int) -> FixedTopology:
    """Undirected path ``0 - 1 - ... - (n-1)``."""
    n = positive_int("n", n)
    return _undirected(n, [(i, i + 1) for i in range(n - 1)])


def star(n: int) -> FixedTopology:
    """Undirected star with centre agent 0."""
    n = positive_int("n", n)
    return _undirected(n, [(0, i) for i in range(1, n)])


def complete(n: int) -> FixedTopology:
    """Complete undirected graph."""
    n = positive_int("n", n)
    A = np.ones((n, n)) - np.eye(n)
    return FixedTopology(A)


def random_connected(n: int, p: float, seed: int | np.random.SeedSequence) -> FixedTopology:
    """Seeded random undirected graph that is connected by construction.

    A random recursive spanning tree (the agents in a random order, each
    attached to a uniformly chosen earlier one) united with an Erdos-Renyi graph
    ``G(n, p)``.  The same seed gives the same graph.

    Parameters
    ----------
    n : int
        Number of agents, ``n >= 1``.
    p : float
        Extra-edge probability in ``[0, 1]``.
    seed : int or numpy.random.SeedSequence
    """
    n = positive_int("n", n)
    if (
        isinstance(p, bool)
        or not isinstance(p, numbers.Real)
        or not 0.0 <= float(p) <= 1.0
        or math.isnan(float(p))
    ):
        raise ValidationError(describe("p", "a probability in [0, 1]", p))
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    A = np.zeros((n, n))
    for k in range(1, n):
        i, j = order[k], order[rng.integers(0, k)]
        A[i, j] = A[j, i] = 1.0
    extra = np.triu(rng.random((n, n)) < float(p), k=1)
    A[extra] = 1.0
    A = np.maximum(A, A.T)
    np.fill_diagonal(A, 0.0)
    return FixedTopology(A)
