"""Coordination metrics (dissertation ch. 6-8; Olfati-Saber 2006, section VIII).

Every function accepts a snapshot of shape ``(N, dim)`` (returning a float) or
a trajectory ``(T, N, dim)`` (returning a ``(T,)`` array), with agents on the
middle axis.  Distances are Euclidean unless stated otherwise.

Edge convention of the proximity metrics: ``E(q)`` is the set of **unordered**
pairs ``{i, j}`` with ``||q_j - q_i|| < r`` (the undirected disk graph of
Olfati-Saber eq. (3)); each pair is counted once.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .._validate import as_array, positive
from ..errors import ShapeError, ValidationError, describe
from ..graphs import FixedTopology
from ..potentials import FlockingParams, psi_alpha, psi_fixed, sigma_norm

__all__ = [
    "velocity_mismatch",
    "deviation_energy",
    "relative_connectivity",
    "cohesion_radius",
    "min_distance",
    "consensus_disagreement",
    "formation_error",
    "leader_tracking_error",
    "hamiltonian",
]


def _states(name: str, x) -> tuple[np.ndarray, bool]:
    arr = as_array(name, x)
    if arr.ndim == 2:
        return arr[None], True
    if arr.ndim == 3:
        return arr, False
    raise ShapeError(
        describe(name, "a snapshot (N, dim) or a trajectory (T, N, dim)", f"shape {arr.shape}")
    )


def _out(values, single: bool):
    values = np.asarray(values, dtype=np.float64)
    return float(values[0]) if single else values


def _pairs_strict(q: np.ndarray, r: float) -> np.ndarray:
    """Unordered pairs ``(i, j)``, ``i < j``, with ``||q_i - q_j|| < r`` (strict)."""
    if q.shape[0] < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = cKDTree(q).query_pairs(r, output_type="ndarray")
    if pairs.size == 0:
        return pairs
    d = np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1)
    return pairs[d < r]


#: Largest group whose snapshots are searched for pairs all at once (every pair's
#: distance, batched over time); larger groups use a k-d tree per snapshot.
_DENSE_MAX_AGENTS = 128
#: Pair distances held at once by the batched search (snapshots x pairs).
_DENSE_BLOCK = 1 << 21


def _dense_blocks(q: np.ndarray):
    """Every pair's distance, in blocks of snapshots; ``None`` for groups larger than
    ``_DENSE_MAX_AGENTS``.

    Returns ``(i, j, blocks)``: the unordered pairs ``i[k] < j[k]``
    (``numpy.triu_indices`` order) and an iterator of ``(start, dist)`` with
    ``dist[s, k] = ||q_i - q_j||`` at snapshot ``start + s``.
    """
    T, n = q.shape[:2]
    if n > _DENSE_MAX_AGENTS:
        return None
    i, j = np.triu_indices(n, 1)
    step = max(1, _DENSE_BLOCK // max(1, i.size))

    def blocks():
        for start in range(0, T, step):
            qb = q[start : start + step]
            yield start, np.linalg.norm(qb[:, i] - qb[:, j], axis=-1)

    return i, j, blocks()


def velocity_mismatch(p: ArrayLike) -> float | np.ndarray:
    """Velocity mismatch ``K = (1/N) sum_i ||p_i - p_bar||^2``, ``p_bar = (1/N) sum_i p_i``.

    Twice the kinetic energy of the motion relative to the centre of mass, per
    agent (Olfati-Saber 2006, section VIII, "velocity mismatch"; our
    normalisation by ``N``).
    """
    p, single = _states("p", p)
    dev = p - p.mean(axis=1, keepdims=True)
    return _out(np.einsum("tik,tik->t", dev, dev) / p.shape[1], single)


def deviation_energy(q: ArrayLike, d: float, r: float) -> float | np.ndarray:
    """Deviation energy ``E(q) = 1/(|E(q)| + 1) sum_({i,j} in E(q)) (||q_j - q_i|| - d)^2``.

    Olfati-Saber (2006), eq. (7): a measure of how far the proximity graph is
    from an alpha-lattice.  ``E(q)`` = unordered pairs closer than ``r``, each
    counted once (Olfati-Saber's double sum over ``i`` and ``j in N_i`` counts
    each pair twice).

    Parameters
    ----------
    q : (N, dim) or (T, N, dim)
    d : float
        Desired distance, ``0 < d < r``.
    r : float
        Interaction range.
    """
    q, single = _states("q", q)
    d, r = positive("d", d), positive("r", r)
    if not d < r:
        raise ValidationError(describe("d", f"0 < d < r = {r!r}", d))
    dense = _dense_blocks(q)
    if dense is not None:
        out = np.empty(q.shape[0])
        for start, dist in dense[2]:
            near = dist < r
            dev = np.where(near, (dist - d) ** 2, 0.0).sum(axis=1)
            out[start : start + dist.shape[0]] = dev / (near.sum(axis=1) + 1)
        return _out(out, single)
    out = []
    for qt in q:
        pr = _pairs_strict(qt, r)
        dist = np.linalg.norm(qt[pr[:, 0]] - qt[pr[:, 1]], axis=1) if pr.size else np.zeros(0)
        out.append(((dist - d) ** 2).sum() / (dist.size + 1))
    return _out(out, single)


def relative_connectivity(
    q: ArrayLike | None = None, *, r: float | None = None, topology: FixedTopology | None = None
) -> float | np.ndarray:
    """Relative connectivity ``C = rank(L)/(N - 1)`` (Olfati-Saber 2006, section VIII).

    ``C = 1`` exactly when the graph is connected.  Either positions ``q`` with
    the range ``r`` (the undirected disk graph; there ``rank(L) = N - c``, ``c`` the
    number of connected components, which is how it is computed) or a fixed
    ``topology`` (numerical rank of its Laplacian).
    """
    if topology is not None:
        if q is not None or r is not None:
            raise ValidationError(
                describe("topology", "either q and r, or a topology alone", "both")
            )
        if topology.n < 2:
            raise ValidationError(describe("topology", "at least 2 agents", topology.n))
        return float(np.linalg.matrix_rank(topology.laplacian()) / (topology.n - 1))
    if q is None or r is None:
        raise ValidationError(describe("q", "positions with a range r, or a topology", q))
    q, single = _states("q", q)
    r = positive("r", r)
    n = q.shape[1]
    if n < 2:
        raise ValidationError(describe("q", "at least 2 agents", f"shape {q.shape}"))
    dense = _dense_blocks(q)
    if dense is not None:
        i, j, blocks = dense
        out = np.empty(q.shape[0])
        for start, dist in blocks:
            out[start : start + dist.shape[0]] = (n - _components(dist < r, i, j, n)) / (n - 1)
        return _out(out, single)
    out = []
    for qt in q:
        pr = _pairs_strict(qt, r)
        A = scipy.sparse.coo_matrix(
            (np.ones(len(pr)), (pr[:, 0], pr[:, 1]))
            if pr.size
            else (np.zeros(0), (np.zeros(0, int), np.zeros(0, int))),
            shape=(n, n),
        )
        ncomp, _ = scipy.sparse.csgraph.connected_components(A, directed=False)
        out.append((n - ncomp) / (n - 1))
    return _out(out, single)


def _components(near: np.ndarray, i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    """Connected components of each snapshot's graph: ``near[t, k]`` says whether pair
    ``(i[k], j[k])`` is an edge at snapshot ``t``.

    One graph of ``T n`` nodes, snapshot ``t`` on nodes ``t n .. t n + n - 1``: its
    components are the snapshots' components, counted per snapshot from the labels.
    """
    T = near.shape[0]
    t, k = np.nonzero(near)
    A = scipy.sparse.coo_matrix(
        (np.ones(t.size), (t * n + i[k], t * n + j[k])), shape=(T * n, T * n)
    )
    _, labels = scipy.sparse.csgraph.connected_components(A, directed=False)
    labels = np.sort(labels.reshape(T, n), axis=1)
    return 1 + np.count_nonzero(np.diff(labels, axis=1), axis=1)


def cohesion_radius(q: ArrayLike) -> float | np.ndarray:
    """Cohesion radius ``max_i ||q_i - q_bar||`` (Olfati-Saber 2006, Definition 1: cohesive
    flock)."""
    q, single = _states("q", q)
    dev = q - q.mean(axis=1, keepdims=True)
    return _out(np.sqrt(np.einsum("tik,tik->ti", dev, dev)).max(axis=1), single)


def min_distance(q: ArrayLike) -> float | np.ndarray:
    """Minimum inter-agent distance ``min_(i != j) ||q_i - q_j||`` (collision check, ch. 8).

    Every pair's distance for small groups (batched over snapshots), a
    nearest-neighbour query of a k-d tree (``O(N log N)`` per snapshot) for
    larger ones.
    """
    q, single = _states("q", q)
    if q.shape[1] < 2:
        raise ValidationError(describe("q", "at least 2 agents", f"shape {q.shape}"))
    dense = _dense_blocks(q)
    if dense is not None:
        out = np.empty(q.shape[0])
        for start, dist in dense[2]:
            out[start : start + dist.shape[0]] = dist.min(axis=1)
        return _out(out, single)
    out = [cKDTree(qt).query(qt, k=2)[0][:, 1].min() for qt in q]
    return _out(out, single)


def consensus_disagreement(x: ArrayLike) -> float | np.ndarray:
    """Disagreement ``sqrt((1/N) sum_i ||x_i - x_bar||^2)``: RMS distance to the agreement subspace.

    ``x - x_bar`` is the disagreement vector of Olfati-Saber, Fax & Murray (2007),
    section II; zero exactly at consensus.  Apply to positions or velocities.
    """
    x, single = _states("x", x)
    dev = x - x.mean(axis=1, keepdims=True)
    return _out(np.sqrt(np.einsum("tik,tik->t", dev, dev) / x.shape[1]), single)


def formation_error(q: ArrayLike, shape: ArrayLike) -> float | np.ndarray:
    """Formation error ``sqrt((1/N) sum_i ||(q_i - q_bar) - (c_i - c_bar)||^2)`` (dissertation
    ch. 8).

    Zero exactly when ``q_i - q_j = c_i - c_j`` for all pairs (the displacement
    formation up to a translation).
    """
    q, single = _states("q", q)
    c = as_array("shape", shape, shape=q.shape[1:])
    e = (q - q.mean(axis=1, keepdims=True)) - (c - c.mean(axis=0))
    return _out(np.sqrt(np.einsum("tik,tik->t", e, e) / q.shape[1]), single)


def leader_tracking_error(
    x: ArrayLike, x_leader: ArrayLike, mode: str = "max"
) -> float | np.ndarray:
    """Distance of the agents to the virtual leader (dissertation ch. 6-7).

    ``mode="max"``: ``max_i ||x_i - x_0||`` (consensus with a leader, ch. 7);
    ``"rms"``: ``sqrt((1/N) sum_i ||x_i - x_0||^2)``; ``"centroid"``:
    ``||x_bar - x_0||`` (flocking with a gamma-agent, Olfati-Saber Algorithm 2).

    Parameters
    ----------
    x : (N, dim) or (T, N, dim)
    x_leader : (dim,) or (T, dim)
    """
    x, single = _states("x", x)
    lead = as_array("x_leader", x_leader)
    lead = lead[None] if lead.ndim == 1 else lead
    if lead.shape != (x.shape[0], x.shape[2]):
        raise ShapeError(
            describe(
                "x_leader",
                f"shape ({x.shape[2]},) or ({x.shape[0]}, {x.shape[2]})",
                f"shape {lead.shape}",
            )
        )
    if mode == "centroid":
        return _out(np.linalg.norm(x.mean(axis=1) - lead, axis=1), single)
    dist = np.linalg.norm(x - lead[:, None, :], axis=2)
    if mode == "max":
        return _out(dist.max(axis=1), single)
    if mode == "rms":
        return _out(np.sqrt((dist**2).mean(axis=1)), single)
    raise ValidationError(describe("mode", "'max', 'rms' or 'centroid'", mode))


def hamiltonian(
    q: ArrayLike,
    p: ArrayLike,
    params: FlockingParams | None = None,
    *,
    topology: FixedTopology | None = None,
) -> float | np.ndarray:
    """Hamiltonian ``H = sum_(i<j) psi_alpha(||q_j - q_i||_sigma) + 1/2 sum_i ||p_i||^2``.

    Olfati-Saber (2006), eq. (26) (with ``V(q) = 1/2 sum_i sum_(j != i) psi_alpha``,
    i.e. each unordered pair once).  Along Algorithm 1 on the proximity graph
    ``dH/dt = -p^T (L_hat(q) x I) p <= 0``.  Pairs beyond ``r`` contribute the
    constant ``psi_alpha(r_alpha)``; they are counted through the identity
    ``sum_all = sum_(pairs < r) (psi - psi(r_alpha)) + N(N-1)/2 psi(r_alpha)``.

    With ``topology`` (fixed-graph flocking) the potential is instead
    ``sum_({i,j} in E) a_ij psi(||q_j - q_i||_sigma)`` with the no-cutoff
    :func:`~l1coord.potentials.psi_fixed` over the graph's unordered edges.
    """
    q, single = _states("q", q)
    p, _ = _states("p", p)
    if p.shape != q.shape:
        raise ShapeError(describe("p", f"shape {q.shape} (as q)", f"shape {p.shape}"))
    params = FlockingParams() if params is None else params
    n = q.shape[1]
    kinetic = 0.5 * np.einsum("tik,tik->t", p, p)
    pot = np.zeros(q.shape[0])
    if topology is not None:
        if topology.n != n:
            raise ShapeError(describe("topology", f"a graph on {n} agents", topology.n))
        e = topology.edges()
        w = topology.symmetrized().adjacency[e[:, 0], e[:, 1]]
        for k, qt in enumerate(q):
            z = sigma_norm(qt[e[:, 1]] - qt[e[:, 0]], params.eps)
            pot[k] = (w * psi_fixed(z, params)).sum()
    else:
        far = float(psi_alpha(params.r_alpha, params))
        for k, qt in enumerate(q):
            pr = _pairs_strict(qt, params.r)
            z = sigma_norm(qt[pr[:, 1]] - qt[pr[:, 0]], params.eps) if pr.size else np.zeros(0)
            pot[k] = (psi_alpha(z, params) - far).sum() + far * n * (n - 1) / 2
    return _out(pot + kinetic, single)
