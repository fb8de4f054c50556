"""NumPy functions of the artificial potentials: values and gradients.

Vectorised, broadcasting over leading axes, positions of shape ``(..., dim)`` with ``dim``
2 or 3; for users and metrics.  The formulas and their sources are listed in
:mod:`l1coord.potentials`; the scalar kernels compiled inside loops are in
:mod:`l1coord.potentials.kernels`.  ``psi_alpha`` and ``psi_beta`` use the same quadrature
as the kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ValidationError, describe
from .kernels import _GL_W, _GL_X, _PANEL
from .params import FlockingParams

__all__ = [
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


def _f(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def _last_axis_sq(z: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", z, z)


def sigma_norm(z: ArrayLike, eps: float = 0.1) -> np.ndarray:
    """``||z||_sigma = (sqrt(1 + eps ||z||^2) - 1)/eps`` over the last axis (a scalar: ``|z|``)."""
    z = _f(z)
    r2 = z * z if z.ndim == 0 else _last_axis_sq(z)
    return r2 / (np.sqrt(1.0 + eps * r2) + 1.0)


def sigma_norm_grad(z: ArrayLike, eps: float = 0.1) -> np.ndarray:
    """``sigma_eps(z) = z / sqrt(1 + eps ||z||^2)``, the gradient of ``||z||_sigma``."""
    z = _f(z)
    return z / np.sqrt(1.0 + eps * _last_axis_sq(z))[..., None]


def bump(z: ArrayLike, h: float) -> np.ndarray:
    """Bump ``rho_h(z)`` elementwise (Olfati-Saber eq. (10))."""
    z = _f(z)
    mid = 0.5 * (1.0 + np.cos(np.pi * (z - h) / (1.0 - h)))
    return np.where(z < h, 1.0, np.where(z <= 1.0, mid, 0.0))


def phi(z: ArrayLike, a: float = 5.0, b: float = 5.0) -> np.ndarray:
    """``phi(z) = ((a+b) sigma_1(z + c) + (a - b))/2``, ``c = |a-b|/sqrt(4ab)``."""
    z = _f(z)
    c = abs(a - b) / math.sqrt(4.0 * a * b)
    x = z + c
    return 0.5 * ((a + b) * x / np.sqrt(1.0 + x * x) + (a - b))


def _phi_primitive(x, a, b, c):
    return 0.5 * ((a + b) * np.sqrt(1.0 + (x + c) ** 2) + (a - b) * x)


def phi_alpha(z: ArrayLike, params: FlockingParams) -> np.ndarray:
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


def psi_alpha(z: ArrayLike, params: FlockingParams) -> np.ndarray:
    """``psi_alpha(z) = integral_(d_alpha)^z phi_alpha(s) ds`` elementwise (see
    :func:`~l1coord.potentials.kernels.psi_alpha_s`)."""
    return _g_alpha(z, params) - _g_alpha(params.d_alpha, params)


def psi_fixed(z: ArrayLike, params: FlockingParams) -> np.ndarray:
    """No-cutoff pair potential ``integral_(d_alpha)^z phi(s - d_alpha) ds`` (closed form)."""
    z = _f(z)
    return _phi_primitive(z - params.d_alpha, params.a, params.b, params.c) - _phi_primitive(
        0.0, params.a, params.b, params.c
    )


def phi_beta(z: ArrayLike, params: FlockingParams) -> np.ndarray:
    """``phi_beta(z) = rho_h(z/d_beta) (sigma_1(z - d_beta) - 1)``, ``d_beta = ||d'||_sigma``."""
    z = _f(z)
    db = params.d_beta_sigma
    x = z - db
    return bump(z / db, params.h_beta) * (x / np.sqrt(1.0 + x * x) - 1.0)


def psi_beta(z: ArrayLike, params: FlockingParams) -> np.ndarray:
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


def alpha_potential(q_i: ArrayLike, q_j: ArrayLike, params: FlockingParams) -> np.ndarray:
    """``psi_alpha(||q_j - q_i||_sigma)`` for positions of shape ``(..., dim)``."""
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    return psi_alpha(sigma_norm(q_j - q_i, params.eps), params)


def alpha_potential_grad(q_i: ArrayLike, q_j: ArrayLike, params: FlockingParams) -> np.ndarray:
    """Gradient in ``q_i`` of :func:`alpha_potential`: ``-phi_alpha(||q_j - q_i||_sigma) n_ij``.

    ``n_ij = (q_j - q_i)/sqrt(1 + eps ||q_j - q_i||^2)`` (Olfati-Saber eq. (23)).
    """
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    z = q_j - q_i
    return -phi_alpha(sigma_norm(z, params.eps), params)[..., None] * sigma_norm_grad(z, params.eps)


def fixed_alpha_potential(q_i: ArrayLike, q_j: ArrayLike, params: FlockingParams) -> np.ndarray:
    """No-cutoff pair potential ``psi(||q_j - q_i||_sigma)`` of fixed flocking edges."""
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    return psi_fixed(sigma_norm(q_j - q_i, params.eps), params)


def fixed_alpha_potential_grad(
    q_i: ArrayLike, q_j: ArrayLike, params: FlockingParams
) -> np.ndarray:
    """Gradient in ``q_i``: ``-phi(||q_j - q_i||_sigma - d_alpha) n_ij``."""
    q_i, q_j = _f(q_i), _f(q_j)
    _check_dim("q_i", q_i)
    z = q_j - q_i
    g = phi(sigma_norm(z, params.eps) - params.d_alpha, params.a, params.b)
    return -g[..., None] * sigma_norm_grad(z, params.eps)


def sphere_potential(
    q: ArrayLike, centre: ArrayLike, radius: float, params: FlockingParams
) -> np.ndarray:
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


def sphere_potential_grad(
    q: ArrayLike, centre: ArrayLike, radius: float, params: FlockingParams
) -> np.ndarray:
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


def wall_potential(
    q: ArrayLike, point: ArrayLike, normal: ArrayLike, params: FlockingParams
) -> np.ndarray:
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


def wall_potential_grad(
    q: ArrayLike, point: ArrayLike, normal: ArrayLike, params: FlockingParams
) -> np.ndarray:
    """Gradient of :func:`wall_potential`: ``phi_beta(z) s/sqrt(1 + eps s^2) a``; NaN for
    ``s <= 0``."""
    q, y, a = _f(q), _f(point), _f(normal)
    _check_dim("q", q)
    a = a / np.linalg.norm(a)
    s = np.einsum("...k,k->...", q - y, a)
    g = phi_beta(sigma_norm(s, params.eps), params) * s / np.sqrt(1.0 + params.eps * s * s)
    return np.where((s > 0)[..., None], g[..., None] * a, np.nan)


def formation_potential(
    q_i: ArrayLike, q_j: ArrayLike, delta: ArrayLike, k_f: float = 1.0
) -> np.ndarray:
    """Displacement formation potential ``k_f/2 ||q_i - q_j - delta_ij||^2`` (dissertation
    ch. 8)."""
    e = _f(q_i) - _f(q_j) - _f(delta)
    return 0.5 * k_f * _last_axis_sq(e)


def formation_potential_grad(
    q_i: ArrayLike, q_j: ArrayLike, delta: ArrayLike, k_f: float = 1.0
) -> np.ndarray:
    """Gradient in ``q_i``: ``k_f (q_i - q_j - delta_ij)``."""
    return k_f * (_f(q_i) - _f(q_j) - _f(delta))


def distance_formation_potential(
    q_i: ArrayLike, q_j: ArrayLike, distance: ArrayLike, k_f: float = 1.0
) -> np.ndarray:
    """Distance formation potential ``k_f/4 (||q_i - q_j||^2 - d_ij^2)^2``."""
    e = _last_axis_sq(_f(q_i) - _f(q_j)) - _f(distance) ** 2
    return 0.25 * k_f * e * e


def distance_formation_potential_grad(
    q_i: ArrayLike, q_j: ArrayLike, distance: ArrayLike, k_f: float = 1.0
) -> np.ndarray:
    """Gradient in ``q_i``: ``k_f (||q_i - q_j||^2 - d_ij^2)(q_i - q_j)``."""
    z = _f(q_i) - _f(q_j)
    e = _last_axis_sq(z) - _f(distance) ** 2
    return k_f * e[..., None] * z


def collision_potential(s: ArrayLike, R: float, r_s: float) -> np.ndarray:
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


def collision_potential_derivative(s: ArrayLike, R: float, r_s: float) -> np.ndarray:
    """``dV_col/ds = 4 s (s^2 - R^2)(R^2 - r_s^2)/(s^2 - r_s^2)^3`` on ``(r_s, R)``, 0 beyond,
    ``-inf`` at ``s <= r_s``."""
    s = _f(s)
    s2 = s * s
    with np.errstate(divide="ignore", invalid="ignore"):
        v = 4.0 * s * (s2 - R * R) * (R * R - r_s * r_s) / (s2 - r_s * r_s) ** 3
    return np.where(s <= r_s, -np.inf, np.where(s < R, v, 0.0))


def collision_pair_potential(q_i: ArrayLike, q_j: ArrayLike, R: float, r_s: float) -> np.ndarray:
    """``V_col(||q_i - q_j||)``; ``+inf`` for a colliding pair."""
    return collision_potential(np.sqrt(_last_axis_sq(_f(q_i) - _f(q_j))), R, r_s)


def collision_pair_potential_grad(
    q_i: ArrayLike, q_j: ArrayLike, R: float, r_s: float
) -> np.ndarray:
    """Gradient in ``q_i``: ``V_col'(s) (q_i - q_j)/s``, ``s = ||q_i - q_j||``; NaN for a colliding
    pair."""
    z = _f(q_i) - _f(q_j)
    s = np.sqrt(_last_axis_sq(z))
    dv = collision_potential_derivative(s, R, r_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = (dv / s)[..., None] * z
    return np.where((s > r_s)[..., None], g, np.nan)
