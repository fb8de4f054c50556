"""Constants of Olfati-Saber's flocking algorithms and their packed layout.

:class:`FlockingParams` validates the constants and packs them into a float64 array for the
kernels; the ``P_*`` constants index that array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import finite_float, positive
from ..errors import ValidationError, describe

__all__ = [
    "FlockingParams",
    "N_FLOCKING_PARAMS",
    "P_EPS",
    "P_A",
    "P_B",
    "P_C",
    "P_H_ALPHA",
    "P_H_BETA",
    "P_D",
    "P_R",
    "P_D_BETA",
    "P_R_BETA",
    "P_D_ALPHA",
    "P_R_ALPHA",
    "P_D_BETA_SIGMA",
    "P_R_BETA_SIGMA",
    "P_C1",
    "P_C2",
]

# Layout of FlockingParams.pack().
P_EPS, P_A, P_B, P_C = 0, 1, 2, 3
P_H_ALPHA, P_H_BETA = 4, 5
P_D, P_R, P_D_BETA, P_R_BETA = 6, 7, 8, 9
P_D_ALPHA, P_R_ALPHA, P_D_BETA_SIGMA, P_R_BETA_SIGMA = 10, 11, 12, 13
P_C1, P_C2 = 14, 15
N_FLOCKING_PARAMS = 16


def _sigma_scalar(x: float, eps: float) -> float:
    return x * x / (math.sqrt(1.0 + eps * x * x) + 1.0)


@dataclass(frozen=True)
class FlockingParams:
    """Constants of Olfati-Saber's flocking algorithms (dissertation ch. 6).

    Defaults are the standard ones of Olfati-Saber (2006), section VIII:
    ``eps = 0.1, a = b = 5, h_alpha = 0.2, h_beta = 0.9, d = 7, r = 1.2 d,
    d' = 0.6 d, r' = 1.2 d'``.  The navigational gains are our choice:
    ``c1 = 0.2`` and ``c2 = 2 sqrt(c1)`` (critical damping of the centre of
    mass).  ``c1`` is kept weak because the pull of every agent to the same
    point ``q_r`` compresses the lattice: from one jittered grid of 50 agents at
    spacing 5, ``c1 = 0.2`` settles with a deviation energy near 0.4 (r.m.s.
    spacing error about 0.65, 9 % of ``d``), while ``c1 = 0.5`` squeezes pairs
    of agents onto each other (the alpha potential is finite at zero distance,
    Olfati-Saber 2006, Theorem 2).  From other seeded initial conditions
    ``c1 = 0.2`` squeezes pairs too; the ``flocking-ideal`` and
    ``flocking-obstacles`` scenarios use ``c1 = 0.1``, which did not in any
    seed tried.

    Parameters
    ----------
    eps : float
        Sigma-norm parameter, ``> 0``.
    a, b : float
        ``phi`` parameters, ``0 < a <= b`` (else ``phi(0) != 0``).
    h_alpha, h_beta : float
        Bump parameters in ``(0, 1)``.
    d, r : float
        Desired distance and interaction range (Euclidean), ``0 < d < r``;
        ``r`` defaults to ``1.2 d``.
    d_beta, r_beta : float
        Obstacle distance ``d'`` and range ``r'``, ``0 < d' < r'``; defaults
        ``0.6 d`` and ``1.2 d'``.
    c1, c2 : float
        Navigational feedback gains to the gamma-agent, ``> 0``; ``c2`` defaults
        to ``2 sqrt(c1)``.

    Notes
    -----
    Derived defaults (``r``, ``d_beta``, ``r_beta``, ``c2``) are resolved at
    construction; with :func:`dataclasses.replace` pass them again if ``d`` or
    ``c1`` changes.  The sigma-norm images ``d_alpha = ||d||_sigma``,
    ``r_alpha = ||r||_sigma`` (not the Euclidean values) enter ``phi_alpha``.
    """

    eps: float = 0.1
    a: float = 5.0
    b: float = 5.0
    h_alpha: float = 0.2
    h_beta: float = 0.9
    d: float = 7.0
    r: float | None = None
    d_beta: float | None = None
    r_beta: float | None = None
    c1: float = 0.2
    c2: float | None = None

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("eps", positive("eps", self.eps))
        a = positive("a", self.a)
        b = finite_float("b", self.b)
        if not a <= b:
            raise ValidationError(describe("b", f"b >= a = {a!r} (0 < a <= b, so phi(0) = 0)", b))
        set_("a", a)
        set_("b", b)
        for name in ("h_alpha", "h_beta"):
            h = finite_float(name, getattr(self, name))
            if not 0.0 < h < 1.0:
                raise ValidationError(describe(name, "a number in (0, 1)", h))
            set_(name, h)
        d = positive("d", self.d)
        r = 1.2 * d if self.r is None else positive("r", self.r)
        if not d < r:
            raise ValidationError(describe("d", f"0 < d < r = {r!r}", d))
        d_beta = 0.6 * d if self.d_beta is None else positive("d_beta", self.d_beta)
        r_beta = 1.2 * d_beta if self.r_beta is None else positive("r_beta", self.r_beta)
        if not d_beta < r_beta:
            raise ValidationError(describe("d_beta", f"0 < d_beta < r_beta = {r_beta!r}", d_beta))
        c1 = positive("c1", self.c1)
        c2 = 2.0 * math.sqrt(c1) if self.c2 is None else positive("c2", self.c2)
        set_("d", d)
        set_("r", r)
        set_("d_beta", d_beta)
        set_("r_beta", r_beta)
        set_("c1", c1)
        set_("c2", c2)

    @property
    def c(self) -> float:
        """``c = |a - b| / sqrt(4 a b)``."""
        return abs(self.a - self.b) / math.sqrt(4.0 * self.a * self.b)

    @property
    def d_alpha(self) -> float:
        """``||d||_sigma``."""
        return _sigma_scalar(self.d, self.eps)

    @property
    def r_alpha(self) -> float:
        """``||r||_sigma``."""
        return _sigma_scalar(self.r, self.eps)

    @property
    def d_beta_sigma(self) -> float:
        """``||d'||_sigma``."""
        return _sigma_scalar(self.d_beta, self.eps)

    @property
    def r_beta_sigma(self) -> float:
        """``||r'||_sigma``."""
        return _sigma_scalar(self.r_beta, self.eps)

    def pack(self) -> np.ndarray:
        """Float64 array of length :data:`N_FLOCKING_PARAMS`, indexed by the ``P_*`` constants.

        Layout: ``eps, a, b, c, h_alpha, h_beta, d, r, d_beta, r_beta, d_alpha,
        r_alpha, ||d'||_sigma, ||r'||_sigma, c1, c2``.
        """
        return np.array(
            [
                self.eps,
                self.a,
                self.b,
                self.c,
                self.h_alpha,
                self.h_beta,
                self.d,
                self.r,
                self.d_beta,
                self.r_beta,
                self.d_alpha,
                self.r_alpha,
                self.d_beta_sigma,
                self.r_beta_sigma,
                self.c1,
                self.c2,
            ],
            dtype=np.float64,
        )
