"""Artificial potentials of the cooperative laws: values and gradients.

Flocking (dissertation ch. 6; Olfati-Saber, "Flocking for multi-agent dynamic
systems: algorithms and theory", IEEE TAC 51(3), 2006, section II and VII):

* sigma-norm ``||z||_sigma = (sqrt(1 + eps ||z||^2) - 1)/eps`` (eq. (8)), computed as
  ``||z||^2 / (sqrt(1 + eps ||z||^2) + 1)`` (no cancellation), gradient
  ``sigma_eps(z) = z / sqrt(1 + eps ||z||^2)``;
* bump ``rho_h(z) = 1`` on ``[0, h)``, ``(1 + cos(pi (z - h)/(1 - h)))/2`` on
  ``[h, 1]``, ``0`` beyond (eq. (10));
* ``phi(z) = ((a + b) sigma_1(z + c) + (a - b))/2``, ``c = |a - b|/sqrt(4ab)``,
  ``sigma_1(z) = z/sqrt(1 + z^2)`` (eq. (15));
* ``phi_alpha(z) = rho_h(z/r_alpha) phi(z - d_alpha)`` and the pair potential
  ``psi_alpha(z) = integral_(d_alpha)^z phi_alpha(s) ds`` (eq. (16));
* obstacles: ``phi_beta(z) = rho_h(z/d_beta) (sigma_1(z - d_beta) - 1)``,
  ``psi_beta(z) = integral_(d_beta)^z phi_beta(s) ds`` (eq. (56)); the beta-agent
  of a sphere and of a wall (section VII-A);
* fixed-graph pair potential without cutoff, ``psi(z) = integral_(d_alpha)^z phi(s - d_alpha) ds``
  in closed form (our ``ch6-flocking-fixed`` variant: edges keep their force
  beyond ``r``).

Formation (dissertation ch. 8): ``k_f/2 ||q_i - q_j - delta_ij||^2`` (displacement
based), ``k_f/4 (||q_i - q_j||^2 - d_ij^2)^2`` (distance based) and the
collision-avoidance function ``V_col(s) = (min(0, (s^2 - R^2)/(s^2 - r_s^2)))^2``
for ``s > r_s``; at ``s <= r_s`` it is a *collision*: the value is ``+inf`` (and
the derivative ``-inf``), never 0, and the cooperative kernels return a flag.

Accuracy of ``psi_alpha`` and ``psi_beta``: closed form where ``rho_h = 1``
(the primitive of ``phi`` is ``((a+b) sqrt(1 + (x+c)^2) + (a-b) x)/2``); on the
bump interval, composite 10-point Gauss-Legendre quadrature on panels no wider
than 0.5 (the integrand is analytic there, with its nearest complex
singularities at distance 1 from the real axis, so the error is below 1e-15
relative).

Two layers are provided:

* **scalar kernels** (names ending in ``_s``; plain Python with ``math``,
  registered with :func:`numba.extending.register_jitable`, so they run as plain
  Python and compile inside ``numba.njit`` code);
* **NumPy functions** (vectorised, broadcasting over leading axes, positions of
  shape ``(..., dim)``, ``dim`` 2 or 3) for users and metrics.

:class:`FlockingParams` holds the flocking constants and packs them into a float64
array for the kernels; the ``P_*`` constants index that array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from ._validate import finite_float, positive
from .errors import ValidationError, describe

__all__ = [
    # parameters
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
    # scalar kernels
    "sigma_norm_r2",
    "sigma_factor_r2",
    "bump_s",
    "bump_derivative_s",
    "sigma1_s",
    "phi_s",
    "phi_alpha_s",
    "psi_alpha_s",
    "psi_fixed_s",
    "phi_beta_s",
    "psi_beta_s",
    "collision_s",
    "collision_ds_s",
    # NumPy functions
    "sigma_norm",
    "sigma_norm_grad",
    "bump",
    "phi",
    "phi_alpha",
    "psi_alpha",
    "psi_fixed",
    "phi_beta",
    "psi_beta",
    "alpha_potential",
    "alpha_potential_grad",
    "fixed_alpha_potential",
    "fixed_alpha_potential_grad",
    "sphere_potential",
    "sphere_potential_grad",
    "wall_potential",
    "wall_potential_grad",
    "formation_potential",
    "formation_potential_grad",
    "distance_formation_potential",
    "distance_formation_potential_grad",
    "collision_potential",
    "collision_potential_derivative",
    "collision_pair_potential",
    "collision_pair_potential_grad",
]

# Gauss-Legendre rule used on every panel of the bump interval.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)
_GL_X = np.ascontiguousarray(_GL_X, dtype=np.float64)
_GL_W = np.ascontiguousarray(_GL_W, dtype=np.float64)
_PANEL = 0.5  # widest quadrature panel, in units of z

# Layout of FlockingParams.pack().
P_EPS, P_A, P_B, P_C = 0, 1, 2, 3
P_H_ALPHA, P_H_BETA = 4, 5
P_D, P_R, P_D_BETA, P_R_BETA = 6, 7, 8, 9
P_D_ALPHA, P_R_ALPHA, P_D_BETA_SIGMA, P_R_BETA_SIGMA = 10, 11, 12, 13
P_C1, P_C2 = 14, 15
N_FLOCKING_PARAMS = 16


# ====================================================================================
# scalar kernels
# ====================================================================================
@register_jitable
def sigma_norm_r2(r2, eps):
    """``||z||_sigma`` from ``r2 = ||z||^2``: ``r2 / (sqrt(1 + eps r2) + 1)`` (Olfati-Saber
    eq. (8))."""
    return r2 / (math.sqrt(1.0 + eps * r2) + 1.0)


@register_jitable
def sigma_factor_r2(r2, eps):
    """``1/sqrt(1 + eps r2)``: ``grad ||z||_sigma = z * sigma_factor_r2(||z||^2, eps)``."""
    return 1.0 / math.sqrt(1.0 + eps * r2)


# Taylor coefficients (-1)^k / (2k)! of cos, k = 0..11: on [0, pi/2] the truncation
# error is below (pi/2)^24 / 24! < 1e-19, i.e. the polynomial is exact to rounding.
_COS_C = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(12))
(_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9, _C10, _C11) = _COS_C


@register_jitable
def _cos_quarter(theta):
    # cos(theta) for theta in [0, pi/2] by Horner in theta^2 (about 4x cheaper than libm cos,
    # which dominated the per-pair cost of the flocking kernels)
    u = theta * theta
    return _C0 + u * (
        _C1
        + u
        * (
            _C2
            + u
            * (
                _C3
                + u
                * (
                    _C4
                    + u
                    * (_C5 + u * (_C6 + u * (_C7 + u * (_C8 + u * (_C9 + u * (_C10 + u * _C11))))))
                )
            )
        )
    )


@register_jitable
def bump_s(z, h):
    """Bump ``rho_h(z)`` (Olfati-Saber eq. (10)); 1 for ``z < h`` (including ``z < 0``).

    Evaluated as ``cos^2(pi (z - h) / (2 (1 - h)))`` (equal to
    ``(1 + cos(pi (z - h)/(1 - h)))/2``) with a degree-22 Taylor polynomial on
    ``[0, pi/2]``, accurate to rounding.
    """
    if z < h:
        return 1.0
    if z <= 1.0:
        c = _cos_quarter(0.5 * math.pi * (z - h) / (1.0 - h))
        return c * c
    return 0.0


@register_jitable
def bump_derivative_s(z, h):
    """``d rho_h / dz``: ``-pi/(2 (1-h)) sin(pi (z - h)/(1 - h))`` on ``[h, 1]``, else 0."""
    if z < h or z > 1.0:
        return 0.0
    return -0.5 * math.pi / (1.0 - h) * math.sin(math.pi * (z - h) / (1.0 - h))


@register_jitable
def sigma1_s(z):
    """``sigma_1(z) = z / sqrt(1 + z^2)``."""
    return z / math.sqrt(1.0 + z * z)


@register_jitable
def phi_s(z, a, b, c):
    """Uneven sigmoid ``phi(z) = ((a+b) sigma_1(z + c) + (a - b))/2`` (Olfati-Saber eq. (15))."""
    return 0.5 * ((a + b) * sigma1_s(z + c) + (a - b))


@register_jitable
def _phi_primitive_s(x, a, b, c):
    # d/dx of this is phi(x)
    return 0.5 * ((a + b) * math.sqrt(1.0 + (x + c) * (x + c)) + (a - b) * x)


@register_jitable
def phi_alpha_s(z, r_alpha, d_alpha, h, a, b, c):
    """Action function ``phi_alpha(z) = rho_h(z/r_alpha) phi(z - d_alpha)`` (eq. (16))."""
    return bump_s(z / r_alpha, h) * phi_s(z - d_alpha, a, b, c)


@register_jitable
def _g_alpha_s(z, r_alpha, d_alpha, h, a, b, c):
    # G(z) = integral_0^z phi_alpha(s) ds
    zh = h * r_alpha
    g0 = _phi_primitive_s(-d_alpha, a, b, c)
    if z <= zh:
        return _phi_primitive_s(z - d_alpha, a, b, c) - g0
    total = _phi_primitive_s(zh - d_alpha, a, b, c) - g0
    zt = min(z, r_alpha)
    npan = int(math.ceil((zt - zh) / _PANEL))
    if npan < 1:
        npan = 1
    w = (zt - zh) / npan
    for k in range(npan):
        mid = zh + (k + 0.5) * w
        acc = 0.0
        for m in range(_GL_X.shape[0]):
            s = mid + 0.5 * w * _GL_X[m]
            acc += _GL_W[m] * bump_s(s / r_alpha, h) * phi_s(s - d_alpha, a, b, c)
        total += 0.5 * w * acc
    return total


@register_jitable
def psi_alpha_s(z, r_alpha, d_alpha, h, a, b, c):
    """Pair potential ``psi_alpha(z) = integral_(d_alpha)^z phi_alpha(s) ds`` (eq. (16)).

    Closed form on ``[0, h r_alpha]``, Gauss-Legendre on the bump interval,
    constant beyond ``r_alpha``.
    """
    return _g_alpha_s(z, r_alpha, d_alpha, h, a, b, c) - _g_alpha_s(
        d_alpha, r_alpha, d_alpha, h, a, b, c
    )


@register_jitable
def psi_fixed_s(z, d_alpha, a, b, c):
    """Pair potential without cutoff, ``integral_(d_alpha)^z phi(s - d_alpha) ds`` (closed form)."""
    return _phi_primitive_s(z - d_alpha, a, b, c) - _phi_primitive_s(0.0, a, b, c)


@register_jitable
def phi_beta_s(z, d_beta, h):
    """Obstacle action ``phi_beta(z) = rho_h(z/d_beta) (sigma_1(z - d_beta) - 1)`` (eq. (56))."""
    return bump_s(z / d_beta, h) * (sigma1_s(z - d_beta) - 1.0)


@register_jitable
def _g_beta_s(z, d_beta, h):
    # integral_0^z phi_beta(s) ds; primitive of sigma_1(s - d) - 1 is sqrt(1 + (s-d)^2) - s
    zh = h * d_beta
    g0 = math.sqrt(1.0 + d_beta * d_beta)
    if z <= zh:
        return math.sqrt(1.0 + (z - d_beta) * (z - d_beta)) - z - g0
    total = math.sqrt(1.0 + (zh - d_beta) * (zh - d_beta)) - zh - g0
    zt = min(z, d_beta)
    npan = int(math.ceil((zt - zh) / _PANEL))
    if npan < 1:
        npan = 1
    w = (zt - zh) / npan
    for k in range(npan):
        mid = zh + (k + 0.5) * w
        acc = 0.0
        for m in range(_GL_X.shape[0]):
            s = mid + 0.5 * w * _GL_X[m]
            acc += _GL_W[m] * bump_s(s / d_beta, h) * (sigma1_s(s - d_beta) - 1.0)
        total += 0.5 * w * acc
    return total


@register_jitable
def psi_beta_s(z, d_beta, h):
    """Obstacle potential ``psi_beta(z) = integral_(d_beta)^z phi_beta(s) ds``; 0 for
    ``z >= d_beta``."""
    if z >= d_beta:
        return 0.0
    return _g_beta_s(z, d_beta, h) - _g_beta_s(d_beta, d_beta, h)


@register_jitable
def collision_s(s, R, r_s):
    """``V_col(s) = (min(0, (s^2 - R^2)/(s^2 - r_s^2)))^2``; ``+inf`` for ``s <= r_s``
    (collision)."""
    if s <= r_s:
        return math.inf
    if s >= R:
        return 0.0
    f = (s * s - R * R) / (s * s - r_s * r_s)
    return f * f


@register_jitable
def collision_ds_s(s, R, r_s):
    """``dV_col/ds = 4 s (s^2 - R^2)(R^2 - r_s^2)/(s^2 - r_s^2)^3``; ``-inf`` for ``s <= r_s``."""
    if s <= r_s:
        return -math.inf
    if s >= R:
        return 0.0
    s2 = s * s
    den = s2 - r_s * r_s
    return 4.0 * s * (s2 - R * R) * (R * R - r_s * r_s) / (den * den * den)


# ====================================================================================
# parameters
# ====================================================================================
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


# ====================================================================================
# NumPy functions
# ====================================================================================
def _f(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def _last_axis_sq(z: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", z, z)


def sigma_norm(z, eps: float = 0.1) -> np.ndarray:
    """``||z||_sigma = (sqrt(1 + eps ||z||^2) - 1)/eps`` over the last axis (a scalar: ``|z|``)."""
    z = _f(z)
    r2 = z * z if z.ndim == 0 else _last_axis_sq(z)
    return r2 / (np.sqrt(1.0 + eps * r2) + 1.0)


def sigma_norm_grad(z, eps: float = 0.1) -> np.ndarray:
    """``sigma_eps(z) = z / sqrt(1 + eps ||z||^2)``, the gradient of ``||z||_sigma``."""
    z = _f(z)
    return z / np.sqrt(1.0 + eps * _last_axis_sq(z))[..., None]


def bump(z, h: float) -> np.ndarray:
    """Bump ``rho_h(z)`` elementwise (Olfati-Saber eq. (10))."""
    z = _f(z)
    mid = 0.5 * (1.0 + np.cos(np.pi * (z - h) / (1.0 - h)))
    return np.where(z < h, 1.0, np.where(z <= 1.0, mid, 0.0))


def phi(z, a: float = 5.0, b: float = 5.0) -> np.ndarray:
    """``phi(z) = ((a+b) sigma_1(z + c) + (a - b))/2``, ``c = |a-b|/sqrt(4ab)``."""
    z = _f(z)
    c = abs(a - b) / math.sqrt(4.0 * a * b)
    x = z + c
    return 0.5 * ((a + b) * x / np.sqrt(1.0 + x * x) + (a - b))


def _phi_primitive(x, a, b, c):
    return 0.5 * ((a + b) * np.sqrt(1.0 + (x + c) ** 2) + (a - b) * x)


def phi_alpha(z, params: FlockingParams) -> np.ndarray:
    """``phi_alpha(z) = rho_h(z/r_alpha) phi(z - d_alpha)`` elementwise (eq. (16))."""
    z = _f(z)
    return bump(z / params.r_alpha, params.h_alpha) * phi(z - params.d_alpha, params.a, params.b)


def _bump_integral(z, z_flat, z_end, closed, integrand):
    """``integral_0^z`` of an integrand equal to ``closed'`` below ``z_flat`` and zero beyond
    ``z_end``."""
    z = _f(z)
    npan = max(1, int(math.ceil((z_end - z_flat) / _PANEL)))
    w = (z_end - z_flat) / npan
    edges = z_flat + w * np.arange(npan + 1)
    nodes = 0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * w * _GL_X[None, :]
    cum = np.concatenate([[0.0], np.cumsum(0.5 * w * (integrand(nodes) @ _GL_W))])
    zc = np.clip(z, z_flat, z_end)
    k = np.clip(np.floor((zc - z_flat) / w).astype(np.int64), 0, npan - 1)
    lo = edges[k]
    half = 0.5 * (zc - lo)
    s = (lo + half)[..., None] + half[..., None] * _GL_X
    part = half * (integrand(s) @ _GL_W)
    base = closed(np.minimum(z, z_flat)) - closed(0.0)
    return base + np.where(z > z_flat, cum[k] + part, 0.0)


def _g_alpha(z, params: FlockingParams):
    a, b, c, da = params.a, params.b, params.c, params.d_alpha
    return _bump_integral(
        z,
        params.h_alpha * params.r_alpha,
        params.r_alpha,
        lambda s: _phi_primitive(s - da, a, b, c),
        lambda s: phi_alpha(s, params),
    )


def psi_alpha(z, params: FlockingParams) -> np.ndarray:
    """``psi_alpha(z) = integral_(d_alpha)^z phi_alpha(s) ds`` elementwise (see
    :func:`psi_alpha_s`)."""
    return _g_alpha(z, params) - _g_alpha(params.d_alpha, params)


def psi_fixed(z, params: FlockingParams) -> np.ndarray:
    """No-cutoff pair potential ``integral_(d_alpha)^z phi(s - d_alpha) ds`` (closed form)."""
    z = _f(z)
    return _phi_primitive(z - params.d_alpha, params.a, params.b, params.c) - _phi_primitive(
        0.0, params.a, params.b, params.c
    )


def phi_beta(z, params: FlockingParams) -> np.ndarray:
    """``phi_beta(z) = rho_h(z/d_beta) (sigma_1(z - d_beta) - 1)``, ``d_beta = ||d'||_sigma``."""
    z = _f(z)
    db = params.d_beta_sigma
    x = z - db
    return bump(z / db, params.h_beta) * (x / np.sqrt(1.0 + x * x) - 1.0)


def psi_beta(z, params: FlockingParams) -> np.ndarray:
    """``psi_beta(z) = integral_(d_beta)^z phi_beta(s) ds`` (0 for ``z >= d_beta``)."""
    db = params.d_beta_sigma

    def g(x):
        return _bump_integral(
            x,
            params.h_beta * db,
            db,
            lambda s: np.sqrt(1.0 + (s - db) ** 2) - s,
            lambda s: phi_beta(s, params),
        )

    return g(z) - g(db)


def _check_dim(name: str, x: np.ndarray) -> None:
    if x.ndim < 1 or x.shape[-1] not in (2, 3):
        raise ValidationError(
            describe(name, "positions with last axis of length 2 or 3", f"shape {x.shape}")
        )


def alpha_potential(q_i, q_j, params: FlockingParams) -> np.ndarray:
    """``psi_alpha(||q_j - q_i||_sigma)`` for positions of shape ``(..., dim)``."""
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    return psi_alpha(sigma_norm(q_j - q_i, params.eps), params)


def alpha_potential_grad(q_i, q_j, params: FlockingParams) -> np.ndarray:
    """Gradient in ``q_i`` of :func:`alpha_potential`: ``-phi_alpha(||q_j - q_i||_sigma) n_ij``.

    ``n_ij = (q_j - q_i)/sqrt(1 + eps ||q_j - q_i||^2)`` (Olfati-Saber eq. (23)).
    """
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    z = q_j - q_i
    return -phi_alpha(sigma_norm(z, params.eps), params)[..., None] * sigma_norm_grad(z, params.eps)


def fixed_alpha_potential(q_i, q_j, params: FlockingParams) -> np.ndarray:
    """No-cutoff pair potential ``psi(||q_j - q_i||_sigma)`` of fixed flocking edges."""
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    return psi_fixed(sigma_norm(q_j - q_i, params.eps), params)


def fixed_alpha_potential_grad(q_i, q_j, params: FlockingParams) -> np.ndarray:
    """Gradient in ``q_i``: ``-phi(||q_j - q_i||_sigma - d_alpha) n_ij``."""
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    z = q_j - q_i
    g = phi(sigma_norm(z, params.eps) - params.d_alpha, params.a, params.b)
    return -g[..., None] * sigma_norm_grad(z, params.eps)


def sphere_potential(q, centre, radius: float, params: FlockingParams) -> np.ndarray:
    """Obstacle potential ``psi_beta(||q_hat - q||_sigma)`` of a ball (Olfati-Saber section VII-A).

    The beta-agent is the closest point of the sphere, so ``||q_hat - q|| =
    ||q - y|| - R``.  Inside or on the ball the value is ``+inf`` (a collision).
    """
    q, y = _f(q), _f(centre)
    _check_dim("q", q)
    s = np.sqrt(_last_axis_sq(q - y)) - radius
    with np.errstate(invalid="ignore"):
        val = psi_beta(sigma_norm(s, params.eps), params)
    return np.where(s > 0, val, np.inf)


def sphere_potential_grad(q, centre, radius: float, params: FlockingParams) -> np.ndarray:
    """Gradient of :func:`sphere_potential`: ``phi_beta(z) s/sqrt(1 + eps s^2) (q - y)/||q - y||``.

    Equal to ``-phi_beta(z) n_hat`` with ``n_hat = (q_hat - q)/sqrt(1 + eps ||q_hat - q||^2)``;
    NaN inside or on the ball.
    """
    q, y = _f(q), _f(centre)
    _check_dim("q", q)
    dist = np.sqrt(_last_axis_sq(q - y))
    s = dist - radius
    z = sigma_norm(s, params.eps)
    g = phi_beta(z, params) * s / np.sqrt(1.0 + params.eps * s * s)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (g / dist)[..., None] * (q - y)
    return np.where((s > 0)[..., None], out, np.nan)


def wall_potential(q, point, normal, params: FlockingParams) -> np.ndarray:
    """Obstacle potential of the half-space wall ``{x : (x - y) . a <= 0}``, ``a`` the unit normal
    into free space.

    ``s = (q - y) . a`` is the distance to the wall, the beta-agent is the
    projection ``q - s a``; ``+inf`` for ``s <= 0`` (a collision).
    """
    q, y, a = _f(q), _f(point), _f(normal)
    _check_dim("q", q)
    a = a / np.linalg.norm(a)
    s = np.einsum("...k,k->...", q - y, a)
    val = psi_beta(sigma_norm(s, params.eps), params)
    return np.where(s > 0, val, np.inf)


def wall_potential_grad(q, point, normal, params: FlockingParams) -> np.ndarray:
    """Gradient of :func:`wall_potential`: ``phi_beta(z) s/sqrt(1 + eps s^2) a``; NaN for
    ``s <= 0``."""
    q, y, a = _f(q), _f(point), _f(normal)
    _check_dim("q", q)
    a = a / np.linalg.norm(a)
    s = np.einsum("...k,k->...", q - y, a)
    g = phi_beta(sigma_norm(s, params.eps), params) * s / np.sqrt(1.0 + params.eps * s * s)
    return np.where((s > 0)[..., None], g[..., None] * a, np.nan)


def formation_potential(q_i, q_j, delta, k_f: float = 1.0) -> np.ndarray:
    """Displacement formation potential ``k_f/2 ||q_i - q_j - delta_ij||^2`` (dissertation
    ch. 8)."""
    e = _f(q_i) - _f(q_j) - _f(delta)
    return 0.5 * k_f * _last_axis_sq(e)


def formation_potential_grad(q_i, q_j, delta, k_f: float = 1.0) -> np.ndarray:
    """Gradient in ``q_i``: ``k_f (q_i - q_j - delta_ij)``."""
    return k_f * (_f(q_i) - _f(q_j) - _f(delta))


def distance_formation_potential(q_i, q_j, distance, k_f: float = 1.0) -> np.ndarray:
    """Distance formation potential ``k_f/4 (||q_i - q_j||^2 - d_ij^2)^2``."""
    e = _last_axis_sq(_f(q_i) - _f(q_j)) - _f(distance) ** 2
    return 0.25 * k_f * e * e


def distance_formation_potential_grad(q_i, q_j, distance, k_f: float = 1.0) -> np.ndarray:
    """Gradient in ``q_i``: ``k_f (||q_i - q_j||^2 - d_ij^2)(q_i - q_j)``."""
    z = _f(q_i) - _f(q_j)
    e = _last_axis_sq(z) - _f(distance) ** 2
    return k_f * e[..., None] * z


def collision_potential(s, R: float, r_s: float) -> np.ndarray:
    """``V_col(s) = (min(0, (s^2 - R^2)/(s^2 - r_s^2)))^2`` for ``s > r_s``; ``+inf`` at
    ``s <= r_s``.

    Zero for ``s >= R``, unbounded as ``s -> r_s``; a distance at or below ``r_s``
    is a collision and is returned as ``+inf``, never 0.
    """
    s = _f(s)
    s2 = s * s
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.minimum(0.0, (s2 - R * R) / (s2 - r_s * r_s))
    return np.where(s > r_s, f * f, np.inf)


def collision_potential_derivative(s, R: float, r_s: float) -> np.ndarray:
    """``dV_col/ds = 4 s (s^2 - R^2)(R^2 - r_s^2)/(s^2 - r_s^2)^3`` on ``(r_s, R)``, 0 beyond,
    ``-inf`` at ``s <= r_s``."""
    s = _f(s)
    s2 = s * s
    with np.errstate(divide="ignore", invalid="ignore"):
        v = 4.0 * s * (s2 - R * R) * (R * R - r_s * r_s) / (s2 - r_s * r_s) ** 3
    return np.where(s <= r_s, -np.inf, np.where(s < R, v, 0.0))


def collision_pair_potential(q_i, q_j, R: float, r_s: float) -> np.ndarray:
    """``V_col(||q_i - q_j||)``; ``+inf`` for a colliding pair."""
    return collision_potential(np.sqrt(_last_axis_sq(_f(q_i) - _f(q_j))), R, r_s)


def collision_pair_potential_grad(q_i, q_j, R: float, r_s: float) -> np.ndarray:
    """Gradient in ``q_i``: ``V_col'(s) (q_i - q_j)/s``, ``s = ||q_i - q_j||``; NaN for a colliding
    pair."""
    z = _f(q_i) - _f(q_j)
    s = np.sqrt(_last_axis_sq(z))
    dv = collision_potential_derivative(s, R, r_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = (dv / s)[..., None] * z
    return np.where((s > r_s)[..., None], g, np.nan)
