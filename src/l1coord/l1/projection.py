"""The projection operator and the projection-based adaptive law.

Source: C. Cao and N. Hovakimyan, "Design and analysis of a novel L1 adaptive
control architecture with guaranteed transient performance", IEEE TAC 53(2), 2008,
and the projection operator of J.-B. Pomet and L. Praly (IEEE TAC 37(6), 1992) in
the form of E. Lavretsky and K. Wise, *Robust and Adaptive Control*, Springer 2013.
The dissertation (chapter 2) uses the piecewise-constant law
instead; this law is the alternative that the L1 literature offers beside it.

Convex bound function, for ``theta_max > 0`` and ``epsilon > 0``:

.. math::

    f(\\theta) = \\frac{(\\epsilon + 1)\\,\\theta^T\\theta - \\theta_{max}^2}
                      {\\epsilon\\,\\theta_{max}^2}, \\qquad
    \\nabla f(\\theta) = \\frac{2 (\\epsilon + 1)}{\\epsilon\\,\\theta_{max}^2}\\,\\theta .

``{f <= 0}`` is the ball ``|theta| <= theta_max / sqrt(1 + epsilon)`` and ``{f <= 1}`` the
ball ``|theta| <= theta_max``.  The projection operator is

.. math::

    \\mathrm{Proj}(\\theta, y) =
    \\begin{cases}
        y - \\dfrac{\\nabla f\\,\\nabla f^T}{|\\nabla f|^2}\\, y\\, f(\\theta)
            & f(\\theta) > 0 \\text{ and } y^T \\nabla f(\\theta) > 0, \\\\
        y & \\text{otherwise.}
    \\end{cases}

Properties (all tested):

* it is the identity where ``f <= 0`` and where ``y`` points inward (``y^T grad f <= 0``);
* it changes only the component of ``y`` along ``grad f``, and scales the outward
  component by ``1 - f``: ``grad f^T Proj(theta, y) = (1 - f) grad f^T y``, so between
  ``f = 0`` and ``f = 1`` the outward component is reduced and at ``f = 1`` removed;
* hence under ``theta' = Gamma Proj(theta, y)`` with a scalar ``Gamma > 0`` the estimate
  stays in ``{f <= 1}`` (``|theta| <= theta_max``) if it starts there;
* ``(theta - theta_star)^T (Proj(theta, y) - y) <= 0`` for every ``theta_star`` with
  ``f(theta_star) <= 0``, the inequality the Lyapunov analysis of the law uses.

Kernels follow docs/kernels.md: plain functions over float64 arrays, output written in
place, no allocation, compilable by Numba and runnable as plain Python.  Each kernel is
self-contained (it calls no other kernel), so each can be wrapped in ``numba.njit`` alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .._validate import as_square, as_vector, check_hurwitz, positive
from ..errors import ParameterTypeError, ValidationError, describe

__all__ = [
    "ProjectionBound",
    "ProjectionLaw",
    "bound_function",
    "bound_gradient",
    "project",
    "projection_law_rate",
]


@dataclass(frozen=True)
class ProjectionBound:
    """Parameters of the convex bound function ``f`` of the projection operator.

    Parameters
    ----------
    theta_max : float
        Radius of the set ``{f <= 1} = {|theta| <= theta_max}`` in which the estimate
        is kept; choose it above the norm of the true parameter (the true parameter
        should lie in ``{f <= 0} = {|theta| <= theta_max / sqrt(1 + epsilon)}``).
    epsilon : float
        Width of the boundary layer ``0 < f <= 1``, where the operator acts (``> 0``).

    Notes
    -----
    ``pack()`` returns the kernel parameter vector ``prm = [theta_max, epsilon]``.
    """

    theta_max: float
    epsilon: float = 0.1

    def __post_init__(self):
        object.__setattr__(self, "theta_max", positive("theta_max", self.theta_max))
        object.__setattr__(self, "epsilon", positive("epsilon", self.epsilon))

    @property
    def inner_radius(self) -> float:
        """Radius ``theta_max / sqrt(1 + epsilon)`` of ``{f <= 0}``, where Proj is the identity."""
        return self.theta_max / math.sqrt(1.0 + self.epsilon)

    def pack(self) -> np.ndarray:
        """Kernel parameters ``[theta_max, epsilon]`` as a float64 array."""
        return np.array([self.theta_max, self.epsilon], dtype=np.float64)


def bound_function(theta: np.ndarray, prm: np.ndarray) -> float:
    """Kernel: ``f(theta) = ((eps + 1) theta^T theta - theta_max^2) / (eps theta_max^2)``.

    Parameters
    ----------
    theta : (q,) float64 array
    prm : float64 array
        ``[theta_max, epsilon]`` (:meth:`ProjectionBound.pack`).
    """
    theta_max = prm[0]
    eps = prm[1]
    sq = 0.0
    for k in range(theta.shape[0]):
        sq += theta[k] * theta[k]
    tm2 = theta_max * theta_max
    return ((eps + 1.0) * sq - tm2) / (eps * tm2)


def bound_gradient(theta: np.ndarray, prm: np.ndarray, out: np.ndarray) -> None:
    """Kernel: ``out = grad f(theta) = 2 (eps + 1) theta / (eps theta_max^2)``.

    ``out`` may be ``theta`` itself.
    """
    scale = 2.0 * (prm[1] + 1.0) / (prm[1] * prm[0] * prm[0])
    for k in range(theta.shape[0]):
        out[k] = scale * theta[k]


def project(theta: np.ndarray, y: np.ndarray, prm: np.ndarray, out: np.ndarray) -> None:
    """Kernel: ``out = Proj(theta, y)``.

    ``Proj(theta, y) = y - grad f grad f^T y f(theta) / |grad f|^2`` when ``f(theta) > 0``
    and ``y^T grad f(theta) > 0``, and ``y`` otherwise (module docstring).  Since
    ``grad f`` is parallel to ``theta``, the projected case reads
    ``out = y - theta (theta^T y) f(theta) / (theta^T theta)``.

    Parameters
    ----------
    theta, y : (q,) float64 arrays
        Current estimate and proposed update direction.
    prm : float64 array
        ``[theta_max, epsilon]`` (:meth:`ProjectionBound.pack`).
    out : (q,) float64 array
        Written in place; may be ``y`` or ``theta`` itself.
    """
    q = theta.shape[0]
    ty = 0.0
    tt = 0.0
    for k in range(q):
        ty += theta[k] * y[k]
        tt += theta[k] * theta[k]
    tm2 = prm[0] * prm[0]
    f = ((prm[1] + 1.0) * tt - tm2) / (prm[1] * tm2)
    # grad f = c theta with c > 0, so y^T grad f > 0 <=> theta^T y > 0.
    if f > 0.0 and ty > 0.0:
        coef = ty * f / tt
        for k in range(q):
            out[k] = y[k] - coef * theta[k]
    else:
        for k in range(q):
            out[k] = y[k]


def projection_law_rate(
    theta_hat: np.ndarray, x: np.ndarray, xtilde: np.ndarray, prm: np.ndarray, out: np.ndarray
) -> None:
    """Kernel: ``out = theta_hat' = Gamma Proj(theta_hat, -x xtilde^T P b)``.

    The adaptive law of Cao and Hovakimyan (2008): for the plant
    ``x' = A_m x + b (omega u + theta^T x)`` and predictor
    ``xhat' = A_m xhat + b (omega_hat u + theta_hat^T x)``, with the prediction error
    ``xtilde = xhat - x`` and ``A_m^T P + P A_m = -Q``, the parameter estimate follows
    ``theta_hat' = Gamma Proj(theta_hat, -x (xtilde^T P b))``.

    Parameters
    ----------
    theta_hat : (q,) float64 array
        Current estimate.
    x : (q,) float64 array
        Regressor, the plant state ``x`` in the law above (``q = n``).  A regressor
        ``[1.0]`` gives the disturbance law ``sigma_hat' = Gamma Proj(sigma_hat, -xtilde^T P b)``.
    xtilde : (n,) float64 array
        Prediction error ``xhat - x``.
    prm : float64 array
        ``[Gamma, theta_max, epsilon, (P b)_0, ..., (P b)_(n-1)]``
        (:meth:`ProjectionLaw.pack`).
    out : (q,) float64 array
        Written in place; it may be any of the input arrays (all sums are formed
        before the first write).
    """
    n = xtilde.shape[0]
    q = theta_hat.shape[0]
    gamma = prm[0]
    s = 0.0
    for k in range(n):
        s += xtilde[k] * prm[3 + k]
    # y = -x s; evaluate Proj(theta_hat, y) without forming y.
    ty = 0.0
    tt = 0.0
    for k in range(q):
        ty -= theta_hat[k] * x[k] * s
        tt += theta_hat[k] * theta_hat[k]
    tm2 = prm[1] * prm[1]
    f = ((prm[2] + 1.0) * tt - tm2) / (prm[2] * tm2)
    if f > 0.0 and ty > 0.0:
        coef = ty * f / tt
        for k in range(q):
            out[k] = gamma * (-x[k] * s - coef * theta_hat[k])
    else:
        for k in range(q):
            out[k] = -gamma * x[k] * s


@dataclass(frozen=True, eq=False)
class ProjectionLaw:
    """Projection-based adaptive law ``theta_hat' = Gamma Proj(theta_hat, -x xtilde^T P b)``.

    Cao and Hovakimyan (2008); ``P`` solves the Lyapunov equation
    ``A_m^T P + P A_m = -Q`` (computed here with
    ``scipy.linalg.solve_continuous_lyapunov(A_m.T, -Q)``).

    Parameters
    ----------
    A_m : (n, n) array_like
        Hurwitz state matrix of the predictor.
    b : (n,) array_like
        Input vector.
    Q : (n, n) array_like
        Symmetric positive definite weight.
    Gamma : float
        Adaptation rate, a positive scalar as in the source.  (A matrix gain would need
        the Gamma-weighted operator; with a scalar the invariance of ``{f <= 1}`` holds.)
    bound : ProjectionBound
        The projection bound of the estimate.

    Attributes
    ----------
    P : (n, n) ndarray
        Solution of ``A_m^T P + P A_m = -Q`` (symmetric positive definite).
    """

    A_m: np.ndarray
    b: np.ndarray
    Q: np.ndarray
    Gamma: float
    bound: ProjectionBound
    P: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        A_m = as_square("A_m", self.A_m)
        check_hurwitz("A_m", A_m)
        n = A_m.shape[0]
        raw_b = self.b
        if np.ndim(raw_b) == 2 and 1 in np.shape(raw_b):  # accept a column or row vector
            raw_b = np.reshape(raw_b, -1)
        b = as_vector("b", raw_b, n)
        Q = as_square("Q", self.Q, n)
        if not np.allclose(Q, Q.T, rtol=1e-10, atol=1e-12 * max(1.0, float(np.abs(Q).max()))):
            raise ValidationError(describe("Q", "a symmetric matrix", Q.tolist()))
        eig_q = np.linalg.eigvalsh(Q)
        if eig_q[0] <= 0:
            raise ValidationError(
                describe(
                    "Q", "a positive definite matrix", f"eigenvalues {np.round(eig_q, 8).tolist()}"
                )
            )
        gamma = positive("Gamma", self.Gamma)
        if not isinstance(self.bound, ProjectionBound):
            raise ParameterTypeError(
                describe("bound", "a ProjectionBound", type(self.bound).__name__)
            )
        P = scipy.linalg.solve_continuous_lyapunov(A_m.T, -Q)
        P = 0.5 * (P + P.T)
        P.setflags(write=False)
        object.__setattr__(self, "A_m", A_m)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "Gamma", gamma)
        object.__setattr__(self, "P", P)

    @property
    def n_states(self) -> int:
        return self.A_m.shape[0]

    def pack(self) -> np.ndarray:
        """Kernel parameters ``[Gamma, theta_max, epsilon, (P b)...]`` (float64)."""
        return np.concatenate(
            [[self.Gamma, self.bound.theta_max, self.bound.epsilon], self.P @ self.b]
        ).astype(np.float64)

    def rate(self, theta_hat, x, xtilde) -> np.ndarray:
        """``theta_hat'`` for given arrays (convenience wrapper of :func:`projection_law_rate`).

        Parameters
        ----------
        theta_hat, x : (q,) array_like
            Estimate and regressor (``q = n`` for the state regressor).
        xtilde : (n,) array_like
            Prediction error ``xhat - x``.
        """
        xt = as_vector("xtilde", xtilde, self.n_states)
        th = as_vector("theta_hat", theta_hat)
        xr = as_vector("x", x, th.shape[0])
        out = np.empty(th.shape[0])
        projection_law_rate(th, xr, xt, self.pack(), out)
        return out
