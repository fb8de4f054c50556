"""Second-order consensus on ideal agents (dissertation ch. 7).

Ideal agents ``q_i' = p_i``, ``p_i' = u_i``; kernels have the uniform signature
of :mod:`l1coord.cooperative`::

    status = kernel(t, q, p, prm, indptr, indices, weights, leader, out)

with the CSR graph of the agents' in-neighbours (``weights = a_ij``) and
``leader = [q_0, p_0, a_0]`` (length ``3 dim``).  They always return ``-1``
(consensus has no collision notion).

Laws
----
:class:`Consensus` (Ren & Atkins 2007; dissertation ch. 7), potential
``V = 1/2 sum_(i,j) a_ij ||q_i - q_j||^2``::

    u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j))

On a connected undirected graph every agent reaches ``mean q(0) + t mean p(0)``
and ``mean p(0)``.  In modal coordinates (eigenvalues ``lambda_k`` of ``L``)
the closed loop is ``s^2 + gamma lambda_k s + lambda_k = 0``.

:class:`LeaderConsensus` with a virtual leader ``(q_0, p_0, a_0)`` known to the
informed agents (``b_i > 0``)::

    u_i = a_0 - sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j)) - b_i ((q_i - q_0) + gamma (p_i - p_0))

The errors ``e_i = q_i - q_0`` obey ``e'' = -(L + B)(e + gamma e')``, stable
when every agent is reached by the leader's information.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba.extending import register_jitable

from .._validate import as_vector, positive
from ..errors import ShapeError, ValidationError, describe
from .base import CooperativeLaw, library_law_kernels
from .flocking import check_states, fixed_graphs

__all__ = ["Consensus", "LeaderConsensus", "consensus_accel", "leader_consensus_accel"]


@register_jitable
def _consensus_terms(q, p, gamma, indptr, indices, weights, out):
    n, dim = q.shape
    for i in range(n):
        for k in range(dim):
            out[i, k] = 0.0
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            w = weights[e]
            for k in range(dim):
                out[i, k] -= w * ((q[i, k] - q[j, k]) + gamma * (p[i, k] - p[j, k]))


@register_jitable
def consensus_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """``u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j))``; ``prm = [gamma]``. Returns -1."""
    _consensus_terms(q, p, prm[0], indptr, indices, weights, out)
    return -1


@register_jitable
def leader_consensus_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Consensus with a virtual leader; ``prm = [gamma, N, b_0 .. b_(N-1)]``. Returns -1."""
    n, dim = q.shape
    gamma = prm[0]
    _consensus_terms(q, p, gamma, indptr, indices, weights, out)
    for i in range(n):
        b = prm[2 + i]
        for k in range(dim):
            out[i, k] += leader[2 * dim + k] - b * (
                (q[i, k] - leader[k]) + gamma * (p[i, k] - leader[dim + k])
            )
    return -1


def _check_graphs(topology, n: int):
    graphs = fixed_graphs(topology, n)
    for g in graphs:
        if not g.has_spanning_tree():
            raise ValidationError(
                describe(
                    "topology",
                    "a graph with a directed spanning tree (connected, if undirected)",
                    "a disconnected graph",
                    hint="consensus cannot be reached otherwise",
                )
            )
    return graphs


@dataclass(frozen=True)
class Consensus(CooperativeLaw):
    """Second-order consensus ``u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j))`` (dissertation
    ch. 7).

    Parameters
    ----------
    gamma : float
        Velocity gain, ``> 0``.

    Notes
    -----
    :meth:`validate` requires every graph to have a directed spanning tree (for
    undirected graphs: connected).  A directed spanning tree alone does not
    guarantee convergence for every ``gamma`` (Ren & Atkins 2007, Theorem 3.1
    needs ``gamma`` large enough when ``L`` has complex eigenvalues); on
    undirected graphs any ``gamma > 0`` works.
    """

    gamma: float = 1.0

    kernel: ClassVar = staticmethod(consensus_accel)
    uses_leader: ClassVar[bool] = False
    proximity_radius: ClassVar[None] = None

    def __post_init__(self):
        object.__setattr__(self, "gamma", positive("gamma", self.gamma))

    def pack(self) -> np.ndarray:
        """``[gamma]``."""
        return np.array([self.gamma], dtype=np.float64)

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`consensus_accel`."""
        return library_law_kernels(self, consensus_accel)

    def threaded_loop_kernels(self) -> None:
        """``None``: a law on a fixed graph or schedule has no threaded kernel."""
        return None

    def validate(self, q0, p0, topology) -> None:
        """Check states ``(N, dim)`` and that the graph has a spanning tree."""
        q0, _ = check_states(q0, p0)
        _check_graphs(topology, q0.shape[0])

    def modal_rates(self, laplacian_eigenvalues) -> np.ndarray:
        """Decay rates ``-max Re(s)`` of ``s^2 + gamma lambda_k s + lambda_k = 0`` for each nonzero
        ``lambda_k``."""
        lam = np.asarray(laplacian_eigenvalues, dtype=complex)
        lam = lam[np.abs(lam) > 1e-12]
        disc = np.sqrt((self.gamma * lam) ** 2 - 4.0 * lam)
        roots = np.stack([(-self.gamma * lam + disc) / 2, (-self.gamma * lam - disc) / 2])
        return -roots.real.max(axis=0)


@dataclass(frozen=True, eq=False)
class LeaderConsensus(CooperativeLaw):
    """Consensus with a virtual leader ``(q_0, p_0, a_0)`` (dissertation ch. 7, ``ch7-leader``).

    ``u_i = a_0 - sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j)) - b_i
    ((q_i - q_0) + gamma (p_i - p_0))``.

    Parameters
    ----------
    gamma : float
        Velocity gain, ``> 0``.
    b : (N,) array_like
        Pinning gains, ``b_i >= 0``, at least one ``> 0`` (the informed agents).
    """

    gamma: float
    b: np.ndarray

    kernel: ClassVar = staticmethod(leader_consensus_accel)
    uses_leader: ClassVar[bool] = True
    proximity_radius: ClassVar[None] = None

    def __post_init__(self):
        object.__setattr__(self, "gamma", positive("gamma", self.gamma))
        b = as_vector("b", self.b)
        if np.any(b < 0):
            raise ValidationError(describe("b", "non-negative pinning gains", b.tolist()))
        if not np.any(b > 0):
            raise ValidationError(
                describe("b", "at least one informed agent (some b_i > 0)", b.tolist())
            )
        object.__setattr__(self, "b", b)

    @property
    def n(self) -> int:
        """Number of agents."""
        return int(self.b.shape[0])

    def pack(self) -> np.ndarray:
        """``[gamma, N, b_0, ..., b_(N-1)]``."""
        return np.concatenate([[self.gamma, float(self.n)], self.b])

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`leader_consensus_accel`."""
        return library_law_kernels(self, leader_consensus_accel)

    def threaded_loop_kernels(self) -> None:
        """``None``: a law on a fixed graph or schedule has no threaded kernel."""
        return None

    def validate(self, q0, p0, topology) -> None:
        """Check states, sizes, and that the leader's information reaches every agent in every
        graph."""
        q0, _ = check_states(q0, p0)
        if q0.shape[0] != self.n:
            raise ShapeError(describe("q0", f"{self.n} agents (as b)", f"shape {q0.shape}"))
        informed = np.flatnonzero(self.b > 0)
        for g in fixed_graphs(topology, self.n):
            reached = g.reachable_from(informed)
            if not reached.all():
                raise ValidationError(
                    describe(
                        "topology",
                        "every agent reached by the leader's information (through informed agents)",
                        f"agents {np.flatnonzero(~reached).tolist()} unreached",
                    )
                )
