"""Scalar kernels of the artificial potentials (names ending in ``_s``).

Plain Python with :mod:`math`, registered with :func:`numba.extending.register_jitable`:
they run as plain Python and compile inside ``numba.njit`` code (the cooperative laws of
:mod:`l1coord.cooperative` call them per pair).  The formulas and their sources are listed
in :mod:`l1coord.potentials`; the vectorised counterparts are in
:mod:`l1coord.potentials.arrays`.

Accuracy of ``psi_alpha_s`` and ``psi_beta_s``: closed form where ``rho_h = 1`` (the
primitive of ``phi`` is ``((a+b) sqrt(1 + (x+c)^2) + (a-b) x)/2``); on the bump interval,
composite 10-point Gauss-Legendre quadrature on panels no wider than 0.5 (the integrand is
analytic there, with its nearest complex singularities at distance 1 from the real axis, so
the error is below 1e-15 relative).
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

__all__ = [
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
]

# Gauss-Legendre rule used on every panel of the bump interval.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)
_GL_X = np.ascontiguousarray(_GL_X, dtype=np.float64)
_GL_W = np.ascontiguousarray(_GL_W, dtype=np.float64)
_PANEL = 0.5  # widest quadrature panel, in units of z


@register_jitable
def sigma_norm_r2(r2: float, eps: float) -> float:
    """``||z||_sigma`` from ``r2 = ||z||^2``: ``r2 / (sqrt(1 + eps r2) + 1)`` (Olfati-Saber
    eq. (8))."""
    return r2 / (math.sqrt(1.0 + eps * r2) + 1.0)


@register_jitable
def sigma_factor_r2(r2: float, eps: float) -> float:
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
def bump_s(z: float, h: float) -> float:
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
def bump_derivative_s(z: float, h: float) -> float:
    """``d rho_h / dz``: ``-pi/(2 (1-h)) sin(pi (z - h)/(1 - h))`` on ``[h, 1]``, else 0."""
    if z < h or z > 1.0:
        return 0.0
    return -0.5 * math.pi / (1.0 - h) * math.sin(math.pi * (z - h) / (1.0 - h))


@register_jitable
def sigma1_s(z: float) -> float:
    """``sigma_1(z) = z / sqrt(1 + z^2)``."""
    return z / math.sqrt(1.0 + z * z)


@register_jitable
def phi_s(z: float, a: float, b: float, c: float) -> float:
    """Uneven sigmoid ``phi(z) = ((a+b) sigma_1(z + c) + (a - b))/2`` (Olfati-Saber eq. (15))."""
    return 0.5 * ((a + b) * sigma1_s(z + c) + (a - b))


@register_jitable
def _phi_primitive_s(x, a, b, c):
    # d/dx of this is phi(x)
    return 0.5 * ((a + b) * math.sqrt(1.0 + (x + c) * (x + c)) + (a - b) * x)


@register_jitable
def phi_alpha_s(
    z: float, r_alpha: float, d_alpha: float, h: float, a: float, b: float, c: float
) -> float:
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
def psi_alpha_s(
    z: float, r_alpha: float, d_alpha: float, h: float, a: float, b: float, c: float
) -> float:
    """Pair potential ``psi_alpha(z) = integral_(d_alpha)^z phi_alpha(s) ds`` (eq. (16)).

    Closed form on ``[0, h r_alpha]``, Gauss-Legendre on the bump interval,
    constant beyond ``r_alpha``.
    """
    return _g_alpha_s(z, r_alpha, d_alpha, h, a, b, c) - _g_alpha_s(
        d_alpha, r_alpha, d_alpha, h, a, b, c
    )


@register_jitable
def psi_fixed_s(z: float, d_alpha: float, a: float, b: float, c: float) -> float:
    """Pair potential without cutoff, ``integral_(d_alpha)^z phi(s - d_alpha) ds`` (closed form)."""
    return _phi_primitive_s(z - d_alpha, a, b, c) - _phi_primitive_s(0.0, a, b, c)


@register_jitable
def phi_beta_s(z: float, d_beta: float, h: float) -> float:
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
def psi_beta_s(z: float, d_beta: float, h: float) -> float:
    """Obstacle potential ``psi_beta(z) = integral_(d_beta)^z phi_beta(s) ds``; 0 for
    ``z >= d_beta``."""
    if z >= d_beta:
        return 0.0
    return _g_beta_s(z, d_beta, h) - _g_beta_s(d_beta, d_beta, h)


@register_jitable
def collision_s(s: float, R: float, r_s: float) -> float:
    """``V_col(s) = (min(0, (s^2 - R^2)/(s^2 - r_s^2)))^2``; ``+inf`` for ``s <= r_s``
    (collision)."""
    if s <= r_s:
        return math.inf
    if s >= R:
        return 0.0
    f = (s * s - R * R) / (s * s - r_s * r_s)
    return f * f


@register_jitable
def collision_ds_s(s: float, R: float, r_s: float) -> float:
    """``dV_col/ds = 4 s (s^2 - R^2)(R^2 - r_s^2)/(s^2 - r_s^2)^3``; ``-inf`` for ``s <= r_s``."""
    if s <= r_s:
        return -math.inf
    if s >= R:
        return 0.0
    s2 = s * s
    den = s2 - r_s * r_s
    return 4.0 * s * (s2 - R * R) * (R * R - r_s * r_s) / (den * den * den)
