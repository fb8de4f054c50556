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

Three modules, one idea each, all re-exported here:

* :mod:`l1coord.potentials.kernels`: **scalar kernels** (names ending in ``_s``;
  plain Python with ``math``, registered with
  :func:`numba.extending.register_jitable`, so they run as plain Python and
  compile inside ``numba.njit`` code);
* :mod:`l1coord.potentials.arrays`: **NumPy functions** (vectorised,
  broadcasting over leading axes, positions of shape ``(..., dim)``, ``dim`` 2
  or 3) for users and metrics;
* :mod:`l1coord.potentials.params`: :class:`FlockingParams`, the flocking
  constants, which it packs into a float64 array for the kernels; the ``P_*``
  constants index that array.
"""

from __future__ import annotations

from .arrays import (
    alpha_potential,
    alpha_potential_grad,
    bump,
    collision_pair_potential,
    collision_pair_potential_grad,
    collision_potential,
    collision_potential_derivative,
    distance_formation_potential,
    distance_formation_potential_grad,
    fixed_alpha_potential,
    fixed_alpha_potential_grad,
    formation_potential,
    formation_potential_grad,
    phi,
    phi_alpha,
    phi_beta,
    psi_alpha,
    psi_beta,
    psi_fixed,
    sigma_norm,
    sigma_norm_grad,
    sphere_potential,
    sphere_potential_grad,
    wall_potential,
    wall_potential_grad,
)
from .kernels import (
    _cos_quarter as _cos_quarter,  # re-exported: the flocking kernels inline the bump with it
)
from .kernels import (
    bump_derivative_s,
    bump_s,
    collision_ds_s,
    collision_s,
    phi_alpha_s,
    phi_beta_s,
    phi_s,
    psi_alpha_s,
    psi_beta_s,
    psi_fixed_s,
    sigma1_s,
    sigma_factor_r2,
    sigma_norm_r2,
)
from .params import (
    N_FLOCKING_PARAMS,
    P_A,
    P_B,
    P_C,
    P_C1,
    P_C2,
    P_D,
    P_D_ALPHA,
    P_D_BETA,
    P_D_BETA_SIGMA,
    P_EPS,
    P_H_ALPHA,
    P_H_BETA,
    P_R,
    P_R_ALPHA,
    P_R_BETA,
    P_R_BETA_SIGMA,
    FlockingParams,
)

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
