r"""Adaptive disturbance estimation for LTV plants (dissertation section 3.3; reconstructed).

The estimator is built like the piecewise-constant L1 adaptive law of chapter 2
(eqs. 2.3.2-2.3.3).  Predictor, with the *measured* state in the model term,

    ``xhat' = A(t) x + B(t) u + d_hat + A_s (xhat - x)``,   ``xhat(0) = x(0)``,

so that the prediction error ``xtilde = xhat - x`` obeys exactly
``xtilde' = A_s xtilde + d_hat - d``.  Adaptive law, held on ``[i T_s, (i+1) T_s)``:

    ``d_hat = -Phi_s(T_s)^-1 e^(A_s T_s) xtilde(i T_s)``,
    ``Phi_s(T) = integral_0^T e^(A_s s) ds = A_s^-1 (e^(A_s T) - I)``.

Over one period ``xtilde((i+1) T_s) = -integral_0^T_s e^(A_s (T_s - s)) d(i T_s + s) ds``, so for a
constant ``d`` the estimate equals ``e^(A_s T_s) d`` exactly from the second sample on, and for a
slowly varying ``d`` the error is ``O(T_s)``.

The cancellation law needs derivatives ``d^(a)``, ``a < mu`` (``mu`` the largest
controllability index), which the piecewise-constant ``d_hat`` does not have.  **Our choice**:
each component passes through the low-pass filter ``F(s) = (omega_f/(s + omega_f))^N`` realised
in companion form with state ``eta = (d_f, d_f', .., d_f^(N-1))``; for ``N >= mu`` its states are
the continuous derivatives the cancellation uses.  ``F(0) = 1``; the filter adds a lag of
about ``N/omega_f``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from math import comb

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from .._validate import (
    as_square,
    check_hurwitz,
    check_nonsingular,
    positive,
    positive_int,
    steps_per,
)
from ..lti import zoh_matrices

__all__ = [
    "DisturbanceEstimator",
    "estimator_sample",
    "estimator_advance",
    "estimate_identity",
    "estimate_error_bound",
]

_HEADER = 5  # n, N, steps per sample, T_s, h


@dataclass(frozen=True, eq=False)
class DisturbanceEstimator:
    r"""Piecewise-constant disturbance estimator with a low-pass derivative filter.

    Parameters
    ----------
    A_s : (n, n) array_like
        Hurwitz matrix of the predictor.
    T_s : float
        Adaptation period (the estimate is updated at ``t = i T_s``).
    filter_bandwidth : float
        ``omega_f`` of ``F(s) = (omega_f/(s + omega_f))^N``.
    filter_order : int
        ``N``; it must be at least the largest controllability index of the design that uses
        the derivatives (checked where the two meet).

    Raises
    ------
    ValidationError
        Non-Hurwitz ``A_s``, ``T_s <= 0``, ``omega_f <= 0``, ``N < 1``, singular
        ``Phi_s(T_s)``.
    """

    A_s: np.ndarray
    T_s: float
    filter_bandwidth: float = 20.0
    filter_order: int = 3
    n_states: int = field(init=False)

    def __post_init__(self):
        A_s = as_square("A_s", self.A_s)
        check_hurwitz("A_s", A_s)
        object.__setattr__(self, "A_s", A_s)
        object.__setattr__(self, "T_s", positive("T_s", self.T_s))
        object.__setattr__(
            self, "filter_bandwidth", positive("filter_bandwidth", self.filter_bandwidth)
        )
        object.__setattr__(self, "filter_order", positive_int("filter_order", self.filter_order))
        object.__setattr__(self, "n_states", A_s.shape[0])
        check_nonsingular("Phi_s(T_s)", self.phi())

    def phi(self, period: float | None = None) -> np.ndarray:
        """``Phi_s(T) = integral_0^T e^(A_s s) ds``, exact (:func:`l1coord.lti.zoh_matrices`)."""
        T = self.T_s if period is None else positive("period", period)
        return zoh_matrices(self.A_s, np.eye(self.n_states), T)[1]

    def adaptation_matrix(self) -> np.ndarray:
        """``-Phi_s(T_s)^-1 e^(A_s T_s)``: ``d_hat = adaptation_matrix() @ xtilde(i T_s)``."""
        E, Phi = zoh_matrices(self.A_s, np.eye(self.n_states), self.T_s)
        return -np.linalg.solve(Phi, E)

    def estimate(self, xtilde) -> np.ndarray:
        """The adaptive law applied to a prediction error ``xtilde`` ``(n,)`` or ``(k, n)``."""
        return np.asarray(xtilde, dtype=np.float64) @ self.adaptation_matrix().T

    def filter_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        r"""``(A_f, b_f)`` of one filter channel: ``eta' = A_f eta + b_f d_hat``.

        ``A_f`` is the companion matrix of ``(s + omega_f)^N``, ``b_f = omega_f^N e_N``;
        ``eta_k = d_f^(k)``.
        """
        N, w = self.filter_order, self.filter_bandwidth
        Af = np.zeros((N, N))
        Af[:-1, 1:] = np.eye(N - 1)
        Af[-1] = [-comb(N, k) * w ** (N - k) for k in range(N)]
        bf = np.zeros(N)
        bf[-1] = w**N
        return Af, bf

    def state_layout(self) -> dict[str, tuple[slice, tuple[int, ...]]]:
        """Layout of the estimator state ``cs``: name -> (slice, shape).

        ``xhat`` (n,), ``d_hat`` (n,), ``eta`` (n, N) with ``eta[i, k] = d_f_i^(k)``.
        """
        n, N = self.n_states, self.filter_order
        return {
            "xhat": (slice(0, n), (n,)),
            "d_hat": (slice(n, 2 * n), (n,)),
            "eta": (slice(2 * n, 2 * n + n * N), (n, N)),
        }

    def param_layout(self, h: float) -> dict[str, tuple[slice, tuple[int, ...]]]:
        """Layout of :meth:`pack`: name -> (slice, shape)."""
        n, N = self.n_states, self.filter_order
        o = _HEADER
        out = {"header": (slice(0, _HEADER), (_HEADER,))}
        for name, shape in (
            ("adaptation", (n, n)),
            ("exp_As_h", (n, n)),
            ("phi_h", (n, n)),
            ("A_s", (n, n)),
            ("filter_Ad", (N, N)),
            ("filter_Bd", (N,)),
        ):
            size = int(np.prod(shape))
            out[name] = (slice(o, o + size), shape)
            o += size
        return out

    def pack(self, h: float) -> np.ndarray:
        """Float64 parameters for the kernels, for an integration step ``h``.

        Layout (:meth:`param_layout`): header ``[n, N, T_s/h, T_s, h]``, the adaptation matrix,
        ``e^(A_s h)``, ``Phi_s(h)``, ``A_s`` and the exact ZOH matrices of one filter channel
        over ``h``.

        Raises
        ------
        ValidationError
            ``T_s`` is not an integer multiple of ``h``.
        """
        h = positive("h", h)
        steps = steps_per("T_s", self.T_s, h)
        n, N = self.n_states, self.filter_order
        E_h, Phi_h = zoh_matrices(self.A_s, np.eye(n), h)
        Af, bf = self.filter_matrices()
        Fd, Fb = zoh_matrices(Af, bf[:, None], h)
        parts = [
            np.array([n, N, steps, self.T_s, h], dtype=np.float64),
            self.adaptation_matrix().ravel(),
            E_h.ravel(),
            Phi_h.ravel(),
            self.A_s.ravel(),
            Fd.ravel(),
            Fb.ravel(),
        ]
        return np.concatenate(parts)


def estimator_sample(x: np.ndarray, pe: np.ndarray, cs: np.ndarray) -> None:
    """Kernel: the adaptive law at a sample, ``d_hat = adaptation @ (xhat - x)`` (writes ``cs``)."""
    n = int(pe[0])
    o = _HEADER
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += pe[o + i * n + j] * (cs[j] - x[j])
        cs[n + i] = acc


def estimator_advance(
    x: np.ndarray, model: np.ndarray, pe: np.ndarray, cs: np.ndarray, scratch: np.ndarray
) -> None:
    """Kernel: advance predictor and filter over one step ``h`` with held inputs (writes ``cs``).

    ``model`` is ``A(t) x + B(t) u`` at the start of the step.  The predictor is stepped
    exactly for the held right-hand side ``model + d_hat - A_s x``:
    ``xhat+ = e^(A_s h) xhat + Phi_s(h) (model + d_hat - A_s x)``; each filter channel is stepped
    with its exact ZOH matrices and the held ``d_hat``.  ``scratch`` has length
    ``>= max(2 n, N)``.
    """
    n = int(pe[0])
    N = int(pe[1])
    o_e = _HEADER + n * n
    o_p = o_e + n * n
    o_a = o_p + n * n
    o_fd = o_a + n * n
    o_fb = o_fd + N * N
    for i in range(n):
        acc = model[i] + cs[n + i]
        for j in range(n):
            acc -= pe[o_a + i * n + j] * x[j]
        scratch[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += pe[o_e + i * n + j] * cs[j] + pe[o_p + i * n + j] * scratch[j]
        scratch[n + i] = acc
    for i in range(n):
        cs[i] = scratch[n + i]
    base = 2 * n
    for c in range(n):
        off = base + c * N
        for k in range(N):
            acc = pe[o_fb + k] * cs[n + c]
            for j in range(N):
                acc += pe[o_fd + k * N + j] * cs[off + j]
            scratch[k] = acc
        for k in range(N):
            cs[off + k] = scratch[k]


def estimate_identity(
    estimator: DisturbanceEstimator,
    disturbance: Callable[[float], ArrayLike],
    times: ArrayLike,
    *,
    nodes: int = 16,
) -> np.ndarray:
    r"""The exact estimate at sample times ``t = (i+1) T_s`` for a perfect predictor.

    ``d_hat = Phi_s(T_s)^-1 e^(A_s T_s) integral_0^T_s e^(A_s (T_s - s)) d(t - T_s + s) ds``
    (module docstring), by Gauss-Legendre quadrature.

    Parameters
    ----------
    estimator : DisturbanceEstimator
    disturbance : callable
        ``d(t)`` -> ``(n,)``.
    times : (k,) array_like
        Sample times ``>= T_s``.
    nodes : int
        Gauss-Legendre nodes of the quadrature.

    Returns
    -------
    (k, n) ndarray
        The estimate at each sample time.
    """
    Ts, A_s = estimator.T_s, estimator.A_s
    E = scipy.linalg.expm(A_s * Ts)
    W = np.linalg.solve(estimator.phi(), E)
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    s = 0.5 * Ts * (xg + 1.0)
    w = 0.5 * Ts * wg
    kern = [wi * scipy.linalg.expm(A_s * (Ts - si)) for si, wi in zip(s, w)]
    out = []
    for t in np.atleast_1d(times):
        acc = sum(
            kk @ np.asarray(disturbance(t - Ts + si), dtype=float).reshape(-1)
            for kk, si in zip(kern, s)
        )
        out.append(W @ acc)
    return np.array(out)


def estimate_error_bound(estimator: DisturbanceEstimator, d_sup: float, d_dot_sup: float) -> float:
    r"""Bound on ``|d_hat(t) - d(t)|`` after the first sample (perfect predictor).

    From the identity of :func:`estimate_identity`, for ``t`` in ``[(i+1) T_s, (i+2) T_s)``:
    ``d_hat - d(t) = (e^(A_s T_s) - I) d(t)
    + W integral_0^T_s e^(A_s (T_s - s)) (d(i T_s + s) - d(t)) ds``
    with ``W = Phi_s^-1 e^(A_s T_s)`` and ``|d(i T_s + s) - d(t)| <= 2 T_s sup|d'|``, so

    ``|d_hat - d| <= ||e^(A_s T_s) - I|| sup|d|
    + 2 T_s ||W|| (integral_0^T_s ||e^(A_s s)|| ds) sup|d'|``.

    Parameters
    ----------
    estimator : DisturbanceEstimator
    d_sup, d_dot_sup : float
        Bounds on ``|d|`` and ``|d'|`` over the horizon.

    Returns
    -------
    float
    """
    Ts, A_s = estimator.T_s, estimator.A_s
    E = scipy.linalg.expm(A_s * Ts)
    W = np.linalg.solve(estimator.phi(), E)
    xg, wg = np.polynomial.legendre.leggauss(16)
    s = 0.5 * Ts * (xg + 1.0)
    integral = float(
        sum(0.5 * Ts * wi * np.linalg.norm(scipy.linalg.expm(A_s * si), 2) for si, wi in zip(s, wg))
    )
    return float(
        np.linalg.norm(E - np.eye(A_s.shape[0]), 2) * d_sup
        + 2.0 * Ts * np.linalg.norm(W, 2) * integral * d_dot_sup
    )
