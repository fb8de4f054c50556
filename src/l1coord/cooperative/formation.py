"""Formation control with collision avoidance on ideal agents (dissertation ch. 8).

Ideal agents ``q_i' = p_i``, ``p_i' = u_i``; the kernel has the uniform signature
of :mod:`l1coord.cooperative`::

    status = formation_accel(t, q, p, prm, indptr, indices, weights, leader, out)

with the CSR of the formation graph (``weights = a_ij``) and
``leader = [q_0, p_0, a_0]`` (length ``3 dim``).  It returns ``-1``, or the
first agent ``i`` with a pair distance ``||q_i - q_j|| <= r_s`` (a collision:
the avoidance potential is infinite there, and the run must stop).

Potential (dissertation ch. 8), desired shape ``c_i``, ``delta_ij = c_i - c_j``::

    V = sum_(ij in E_f) k_f/2 ||q_i - q_j - delta_ij||^2       (displacement based)
      or sum_(ij in E_f) k_f/4 (||q_i - q_j||^2 - d_ij^2)^2    (distance based,
                                                                d_ij = ||c_i - c_j||)
      + k_c sum_(i<j) V_col(||q_i - q_j||),   V_col(s) = (min(0, (s^2 - R^2)/(s^2 - r_s^2)))^2

Law (sums over unordered edges give, per agent, sums over its neighbours)::

    u_i = -grad_(q_i) V - k_v sum_j a_ij (p_i - p_j) + a_0 - k_d (p_i - p_0)

The last two terms are the optional leader feed-forward and damping relative
to the leader velocity (with a zero leader: plain damping ``-k_d p_i``).
The collision term runs over all pairs (O(N^2); formations are small groups).
Potentials can stop at local minima, so convergence to the shape holds from
suitable initial conditions, not from every one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba.extending import register_jitable

from .._validate import as_array, finite_float, positive
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..potentials import collision_ds_s
from .base import CooperativeLaw, library_law_kernels
from .flocking import check_states, fixed_graphs

__all__ = ["Formation", "formation_accel"]

_HEADER = 9


@register_jitable
def formation_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Formation with collision avoidance; ``prm`` = :meth:`Formation.pack`.

    Returns -1 or the first agent with a neighbour at distance ``<= r_s``.
    """
    n, dim = q.shape
    k_f, k_v, k_d, k_c = prm[0], prm[1], prm[2], prm[3]
    big_r, r_s = prm[4], prm[5]
    distance_based = prm[6] != 0.0
    status = -1
    for i in range(n):
        for k in range(dim):
            out[i, k] = leader[2 * dim + k] - k_d * (p[i, k] - leader[dim + k])
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            w = weights[e]
            if distance_based:
                s2 = 0.0
                d2 = 0.0
                for k in range(dim):
                    dq = q[i, k] - q[j, k]
                    dc = prm[_HEADER + i * dim + k] - prm[_HEADER + j * dim + k]
                    s2 += dq * dq
                    d2 += dc * dc
                g = k_f * w * (s2 - d2)
                for k in range(dim):
                    out[i, k] -= g * (q[i, k] - q[j, k]) + k_v * w * (p[i, k] - p[j, k])
            else:
                for k in range(dim):
                    delta = prm[_HEADER + i * dim + k] - prm[_HEADER + j * dim + k]
                    out[i, k] -= k_f * w * (q[i, k] - q[j, k] - delta) + k_v * w * (
                        p[i, k] - p[j, k]
                    )
        for j in range(n):
            if j == i:
                continue
            s2 = 0.0
            for k in range(dim):
                dq = q[i, k] - q[j, k]
                s2 += dq * dq
            if s2 >= big_r * big_r:
                continue
            s = math.sqrt(s2)
            if s <= r_s:
                if status < 0:
                    status = i
                continue
            g = k_c * collision_ds_s(s, big_r, r_s) / s
            for k in range(dim):
                out[i, k] -= g * (q[i, k] - q[j, k])
    return status


@dataclass(frozen=True, eq=False)
class Formation(CooperativeLaw):
    """Formation control with collision avoidance (dissertation ch. 8, ``ch8-formation``).

    Parameters
    ----------
    shape : (N, dim) array_like
        Desired positions ``c_i`` (only differences ``c_i - c_j`` matter).
    k_f : float
        Formation gain, ``> 0``.
    k_v : float
        Velocity-agreement gain, ``>= 0``.
    detection_radius : float
        ``R`` where the avoidance potential starts, ``> safety_radius``, and below
        the smallest distance between two desired positions (so that the shape is
        an equilibrium of ``V``).
    safety_radius : float
        ``r_s > 0``; a pair at distance ``<= r_s`` is a collision.
    k_c : float
        Avoidance gain, ``> 0``.
    k_d : float
        Damping relative to the leader velocity, ``>= 0``.  At least one of ``k_v``
        and ``k_d`` must be positive (else nothing dissipates energy).
    distance_based : bool
        Use ``k_f/4 (||q_i - q_j||^2 - d_ij^2)^2`` instead of the displacement
        potential (the shape is then defined up to rotation too, and is unique
        only for rigid formation graphs).
    """

    shape: np.ndarray
    k_f: float = 1.0
    k_v: float = 1.0
    detection_radius: float = 1.0
    safety_radius: float = 0.5
    k_c: float = 1.0
    k_d: float = 0.0
    distance_based: bool = False

    kernel: ClassVar = staticmethod(formation_accel)
    uses_leader: ClassVar[bool] = True
    proximity_radius: ClassVar[None] = None

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        c = as_array("shape", self.shape, ndim=2)
        if c.shape[0] < 2 or c.shape[1] not in (2, 3):
            raise ShapeError(
                describe(
                    "shape", "desired positions (N, dim), N >= 2, dim 2 or 3", f"shape {c.shape}"
                )
            )
        set_("shape", c)
        set_("k_f", positive("k_f", self.k_f))
        set_("k_c", positive("k_c", self.k_c))
        for name in ("k_v", "k_d"):
            v = finite_float(name, getattr(self, name))
            if v < 0:
                raise ValidationError(describe(name, "a non-negative gain", v))
            set_(name, v)
        if self.k_v == 0 and self.k_d == 0:
            raise ValidationError(describe("k_v", "k_v > 0 or k_d > 0 (some damping)", self.k_v))
        r_s = positive("safety_radius", self.safety_radius)
        big_r = positive("detection_radius", self.detection_radius)
        if not r_s < big_r:
            raise ValidationError(
                describe("detection_radius", f"R > safety_radius = {r_s!r}", big_r)
            )
        diff = c[:, None, :] - c[None, :, :]
        dist = np.sqrt((diff**2).sum(-1))
        dmin = float(dist[~np.eye(c.shape[0], dtype=bool)].min())
        if not big_r < dmin:
            raise ValidationError(
                describe(
                    "detection_radius",
                    f"R below the smallest desired distance {dmin!r}",
                    big_r,
                    hint="otherwise the desired shape is not an equilibrium of the potential",
                )
            )
        set_("safety_radius", r_s)
        set_("detection_radius", big_r)
        if not isinstance(self.distance_based, bool):
            raise ParameterTypeError(describe("distance_based", "a bool", self.distance_based))

    @property
    def n(self) -> int:
        """Number of agents."""
        return int(self.shape.shape[0])

    def pack(self) -> np.ndarray:
        """``[k_f, k_v, k_d, k_c, R, r_s, distance_based, N, dim]`` then the shape, row-major."""
        n, dim = self.shape.shape
        head = [
            self.k_f,
            self.k_v,
            self.k_d,
            self.k_c,
            self.detection_radius,
            self.safety_radius,
            float(self.distance_based),
            float(n),
            float(dim),
        ]
        return np.concatenate([np.array(head, float), self.shape.ravel()])

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`formation_accel`."""
        return library_law_kernels(self, formation_accel)

    def threaded_loop_kernels(self) -> None:
        """``None``: a law on a fixed graph or schedule has no threaded kernel."""
        return None

    def validate(self, q0, p0, topology) -> None:
        """Check states against the shape, a connected undirected formation graph, and no pair
        within ``r_s``."""
        q0, _ = check_states(q0, p0)
        if q0.shape != self.shape.shape:
            raise ShapeError(
                describe("q0", f"shape {self.shape.shape} (as the formation)", f"shape {q0.shape}")
            )
        for g in fixed_graphs(topology, self.n):
            if g.is_directed or not g.is_connected():
                raise ValidationError(
                    describe(
                        "topology",
                        "a connected undirected formation graph",
                        "a directed or disconnected graph",
                    )
                )
        diff = q0[:, None, :] - q0[None, :, :]
        dist = np.sqrt((diff**2).sum(-1)) + np.diag(np.full(self.n, np.inf))
        i, j = np.unravel_index(np.argmin(dist), dist.shape)
        if dist[i, j] <= self.safety_radius:
            raise ValidationError(
                describe(
                    "q0",
                    f"every pair farther apart than safety_radius = {self.safety_radius!r}",
                    f"agents {int(i)} and {int(j)} at distance {float(dist[i, j])!r}",
                )
            )
