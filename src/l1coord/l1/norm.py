"""The L1 norm of a stable LTI system.

For a stable, proper system ``G(s) = C (sI - A)^-1 B + D`` with impulse response
``g(t) = C e^(A t) B`` (``t > 0``) the L1 norm (the induced L-infinity gain) is

.. math::

    \\|G\\|_{\\mathcal{L}_1} = \\max_i \\sum_j \\Big( \\int_0^\\infty |g_{ij}(t)|\\,dt
                               + |D_{ij}| \\Big),

the maximum row sum over outputs ``i`` (Cao and Hovakimyan, IEEE TAC 53(2), 2008,
and Hovakimyan and Cao, *L1 Adaptive Control Theory*, SIAM 2010, appendix;
dissertation chapter 2 uses it in the stability conditions).  See
:func:`l1_norm_details` for the method and its tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .._validate import positive, positive_int
from ..errors import ValidationError, describe
from ..lti import StateSpace, as_state_space, zoh_matrices

__all__ = ["L1NormDetails", "l1_norm", "l1_norm_details", "to_stable_state_space"]

#: Grid steps per radian of the fastest active mode: ``h = 1 / (5 |lambda|)``.
_STEPS_PER_RADIAN = 5.0
#: A mode ``e^(lambda t)`` stops setting the step once ``Re(lambda) t < -_FADE``.
_FADE = 40.0
#: The tail bound is evaluated every this many steps.
_CHECK_EVERY = 4


@dataclass(frozen=True, eq=False)
class L1NormDetails:
    """The L1 norm with its parts and the error bound of the computation.

    Attributes
    ----------
    norm : float
        ``max_i row_sums[i]``.
    row_sums : (p,) ndarray
        ``sum_j (integrals[i, j] + feedthrough[i, j])`` per output ``i``.
    integrals : (p, m) ndarray
        ``integral_0^T |g_ij(t)| dt`` over the computed horizon ``T``.
    feedthrough : (p, m) ndarray
        ``|D_ij|``.
    tail_bound : (p, m) ndarray
        Rigorous upper bound on the neglected tail ``integral_T^inf |g_ij(t)| dt``.
    horizon : float
        The horizon ``T`` at which the tail was cut.
    n_steps : int
        Number of exact steps of the impulse response.
    rtol : float
        The requested relative tolerance.
    """

    norm: float
    row_sums: np.ndarray
    integrals: np.ndarray
    feedthrough: np.ndarray
    tail_bound: np.ndarray
    horizon: float
    n_steps: int
    rtol: float

    def __post_init__(self):
        for name in ("row_sums", "integrals", "feedthrough", "tail_bound"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "norm", float(self.norm))
        object.__setattr__(self, "horizon", float(self.horizon))
        object.__setattr__(self, "n_steps", int(self.n_steps))

    @property
    def error_bound(self) -> float:
        """Upper bound on ``true norm - norm`` from the truncated tail (``>= 0``)."""
        return float(np.max(self.tail_bound.sum(axis=1))) if self.tail_bound.size else 0.0


def to_stable_state_space(system, *, name: str = "system") -> StateSpace:
    """Convert ``system`` to :class:`~l1coord.lti.StateSpace`, refusing improper or unstable ones.

    Parameters
    ----------
    system : StateSpace, TransferFunction, scipy.signal.lti or python-control system
        Anything :func:`l1coord.lti.as_state_space` accepts (continuous time).
    name : str
        Argument name used in error messages.

    Raises
    ------
    ValidationError
        For an improper transfer function, or a realisation with a pole of
        non-negative real part (the message lists the poles).
    ParameterTypeError
        For an object that is not an LTI system, or a discrete-time one.
    """
    ss = as_state_space(system, name=name)
    poles = ss.poles()
    if np.any(poles.real >= 0):
        bad = poles[poles.real >= 0]
        raise ValidationError(
            describe(
                name,
                "a stable system (every pole with negative real part)",
                f"poles {np.round(poles, 8).tolist()}",
                hint=f"unstable or marginal poles {np.round(bad, 8).tolist()}; the L1 norm is "
                "infinite (poles of the given realisation are checked, so cancel unstable "
                "pole-zero pairs first)",
            )
        )
    return ss


def _tail_matrices(A: np.ndarray, C: np.ndarray, sigma_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Weighted observability Gramians ``P[a, i]`` for the tail bound, with their ``alpha``."""
    n = A.shape[0]
    alphas = sigma_min * np.array([0.25, 0.5, 0.75])
    P = np.empty((alphas.size, C.shape[0], n, n))
    for a, alpha in enumerate(alphas):
        Aa = (A + alpha * np.eye(n)).T
        for i in range(C.shape[0]):
            sol = scipy.linalg.solve_continuous_lyapunov(Aa, -np.outer(C[i], C[i]))
            P[a, i] = 0.5 * (sol + sol.T)
    return alphas, P


def _tail_bound(X: np.ndarray, alphas: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``min_alpha sqrt(x_j^T P[alpha, i] x_j / (2 alpha))`` for every (i, j)."""
    quad = np.einsum("kj,aikl,lj->aij", X, P, X)
    bound = np.sqrt(np.maximum(quad, 0.0) / (2.0 * alphas[:, None, None]))
    return bound.min(axis=0)


class _Entry:
    """Impulse-response entry ``g(s) = c e^(A s) x`` on one step, ``x`` the state at its start."""

    __slots__ = ("A", "eye", "rows", "x")

    def __init__(self, A: np.ndarray, rows: np.ndarray, x: np.ndarray):
        self.A, self.rows, self.x = A, rows, x
        self.eye = np.eye(A.shape[0])

    def eval(self, s: float) -> tuple[float, float, float, float]:
        """``(g(s), g'(s), g''(s), integral_0^s g)``, all from one exact exponential.

        The integral is ``c Gamma(s) x`` with ``Gamma(s) = integral_0^s e^(A r) dr``, read
        off the exponential of an augmented matrix (:func:`l1coord.lti.zoh_matrices`).
        """
        ad, gam = zoh_matrices(self.A, self.eye, s)
        v = self.rows @ (ad @ self.x)
        return float(v[0]), float(v[1]), float(v[2]), float(self.rows[0] @ (gam @ self.x))


def _hermite_guess(
    lo: float, hi: float, f_lo: float, f_hi: float, d_lo: float, d_hi: float
) -> float:
    """Zero in ``(lo, hi)`` of the cubic Hermite interpolant of the end values and slopes."""
    w = hi - lo
    a0, a1 = f_lo, d_lo * w
    a2 = 3.0 * (f_hi - f_lo) - (2.0 * d_lo + d_hi) * w
    a3 = 2.0 * (f_lo - f_hi) + (d_lo + d_hi) * w
    tau = f_lo / (f_lo - f_hi)  # linear guess, then Newton on the cubic within (0, 1)
    for _ in range(8):
        p = a0 + tau * (a1 + tau * (a2 + tau * a3))
        dp = a1 + tau * (2.0 * a2 + 3.0 * tau * a3)
        if dp == 0.0:
            break
        nxt = tau - p / dp
        if not 0.0 < nxt < 1.0:
            break
        tau = nxt
    return lo + tau * w


def _root(
    entry: _Entry,
    order: int,
    lo: float,
    hi: float,
    f_lo: float,
    f_hi: float,
    h: float,
    guess: float | None = None,
) -> tuple[float, tuple[float, float, float, float]]:
    """Zero of ``g`` (``order=0``) or ``g'`` (``order=1``) in ``[lo, hi]``.

    Safeguarded Newton iteration on the exact function (bisection whenever a Newton
    step leaves the bracket) from ``guess`` (default: linear interpolation), to
    ``1e-9 h`` for a zero of ``g`` (the error this leaves in the integral of ``|g|`` is
    second order, about ``|g'| (1e-9 h)^2``) and ``1e-6 h`` for an extremum (only the
    sign of ``g`` there is used).  Returns the last evaluated point and
    :meth:`_Entry.eval` there.  If rounding removed the sign change, the end point with
    the smaller value is returned.
    """
    if f_lo == 0.0 or f_hi == 0.0 or f_lo * f_hi > 0.0:
        s = lo if abs(f_lo) <= abs(f_hi) else hi
        return s, entry.eval(s)
    tol = (1e-9 if order == 0 else 1e-6) * h
    s = lo + (hi - lo) * f_lo / (f_lo - f_hi) if guess is None else guess
    vals = entry.eval(s)
    for _ in range(200):
        v, d = vals[order], vals[order + 1]
        if v == 0.0:
            break
        if (v < 0.0) == (f_lo < 0.0):
            lo, f_lo = s, v
        else:
            hi = s
        s_new = s - v / d if d != 0.0 else math.nan
        if not lo < s_new < hi:
            s_new = 0.5 * (lo + hi)
        if abs(s_new - s) <= tol or hi - lo <= tol:
            break
        s = s_new
        vals = entry.eval(s)
    return s, vals


def _abs_integral_with_events(
    entry: _Entry,
    h: float,
    g0: float,
    g1: float,
    dg0: float,
    dg1: float,
    total: float,
    sign_change: bool,
) -> float:
    """``integral_0^h |g|`` over one step that holds a zero (``sign_change``) or an extremum."""
    if sign_change:
        guess = _hermite_guess(0.0, h, g0, g1, dg0, dg1)
        _, (_, _, _, i1) = _root(entry, 0, 0.0, h, g0, g1, h, guess)
        return abs(i1) + abs(total - i1)
    # Same sign (or zero) at both ends, derivative changes sign: one extremum inside.
    s_ext, (g_ext, dg_ext, _, _) = _root(entry, 1, 0.0, h, dg0, dg1, h)
    side = g0 + g1
    if side == 0.0 or g_ext * side >= 0.0:
        return abs(total)
    _, (_, _, _, i1) = _root(
        entry, 0, 0.0, s_ext, g0, g_ext, h, _hermite_guess(0.0, s_ext, g0, g_ext, dg0, dg_ext)
    )
    _, (_, _, _, i2) = _root(
        entry, 0, s_ext, h, g_ext, g1, h, _hermite_guess(s_ext, h, g_ext, g1, dg_ext, dg1)
    )
    return abs(i1) + abs(i2 - i1) + abs(total - i2)


def l1_norm_details(system, *, rtol: float = 1e-6, max_steps: int = 1_000_000) -> L1NormDetails:
    """L1 norm of a stable LTI system, with its parts and the error bound.

    .. math::

        \\|G\\|_{\\mathcal{L}_1} = \\max_i \\sum_j \\Big(\\int_0^\\infty |g_{ij}(t)|\\,dt
                                   + |D_{ij}|\\Big), \\qquad g(t) = C e^{At} B

    (maximum row sum over outputs, feed-through included; Hovakimyan and Cao 2010).

    Notes
    -----
    *Exact stepping.*  The state ``X(t) = e^(A t) B`` is advanced on a grid with the
    exact matrix exponential, ``X(t + h) = e^(A h) X(t)``.  The step is
    ``h = 1 / (5 |lambda|_max)`` over the modes that are still active
    (``Re(lambda) t > -40``), so stiff systems take fine steps only while their fast
    modes last.

    *Exact integrals between zeros.*  On a step the integral of ``g`` itself is exact,
    ``integral_t^(t+h) g = C Gamma(h) X(t)`` with ``Gamma(h) = integral_0^h e^(A s) ds``
    (from the exponential of an augmented matrix).  Where an entry ``g_ij`` keeps its
    sign on a step, ``integral |g_ij| = |integral g_ij|`` exactly.  Where it changes
    sign, the zero is located by a safeguarded Newton iteration on the exact ``g_ij``
    (to ``1e-9 h``, from a cubic Hermite guess) and the pieces are integrated exactly.
    Where ``g_ij`` has the same sign at both ends but its derivative ``C A e^(A t) B``
    changes sign, the extremum is located and, if ``g_ij`` crosses zero there, both
    zeros are found.  A pair of zeros goes undetected only if ``g_ij`` has two extrema
    within one step, i.e. within a fifth of a radian of its fastest active mode.

    *Rigorous tail bound.*  For ``t >= T``, with ``x = X(T) e_j`` and any
    ``0 < alpha < sigma_min = min(-Re(lambda))``, Cauchy-Schwarz gives

    .. math::

        \\int_T^\\infty |g_{ij}| \\le \\sqrt{x^T P_{\\alpha,i} x / (2\\alpha)},\\qquad
        (A + \\alpha I)^T P_{\\alpha,i} + P_{\\alpha,i} (A + \\alpha I) = -c_i^T c_i .

    The smallest of the bounds for ``alpha = sigma_min (1/4, 1/2, 3/4)`` is used.
    Stepping stops at the first ``T`` with
    ``max_i sum_j tail_ij <= (rtol / 2) max_i row_sum_i(T)``; the partial row sums never
    exceed the true ones, so the truncation error of the returned norm is at most
    ``rtol / 2`` times the norm.  The zero location adds an error of order
    ``|g'| (1e-9 h)^2`` per zero (second order in the location error), far below
    ``rtol``.

    Parameters
    ----------
    system : StateSpace, TransferFunction, scipy.signal.lti or python-control system
        A stable, proper, continuous-time system (SISO or MIMO).
    rtol : float, optional
        Relative tolerance on the norm (default ``1e-6``).
    max_steps : int, optional
        Refuse systems that would need more exact steps than this (lightly damped
        modes far from the origin).

    Returns
    -------
    L1NormDetails

    Raises
    ------
    ValidationError
        Unstable or marginally stable realisation (the message lists the poles), an
        improper transfer function, ``rtol`` not positive, or a system needing more
        than ``max_steps`` steps.
    ParameterTypeError
        ``system`` is not an LTI system.
    """
    rtol = positive("rtol", rtol)
    if rtol >= 1.0:
        raise ValidationError(describe("rtol", "a relative tolerance below 1", rtol))
    max_steps = positive_int("max_steps", max_steps)
    ss = to_stable_state_space(system)
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    p, m, n = C.shape[0], B.shape[1], A.shape[0]
    feed = np.abs(D)
    integ = np.zeros((p, m))
    if n == 0 or not np.any(B) or not np.any(C):
        rows = feed.sum(axis=1)
        return L1NormDetails(
            float(rows.max()) if p else 0.0, rows, integ, feed, np.zeros((p, m)), 0.0, 0, rtol
        )

    poles = ss.poles()
    sigma = -poles.real
    mags = np.abs(poles)
    sigma_min = float(sigma.min())
    alphas, P = _tail_matrices(A, C, sigma_min)

    # Up-front estimate of the work: horizon where e^(-sigma_min T) reaches rtol*1e-3.
    horizon_est = (math.log(1e3 / rtol) + n) / sigma_min
    omega_end = float(mags[sigma * horizon_est < _FADE].max(initial=0.0)) or float(mags.min())
    est = horizon_est * _STEPS_PER_RADIAN * omega_end
    if est > max_steps:
        raise ValidationError(
            describe(
                "system",
                f"a system whose impulse response needs at most max_steps={max_steps} exact steps",
                f"about {est:.3g} steps (slowest decay rate {sigma_min:.3g}, "
                f"frequency {omega_end:.3g} rad/s)",
                hint="raise max_steps or loosen rtol",
            )
        )

    CA = C @ A
    deriv_rows = np.stack([C, CA, CA @ A], axis=1)  # (p, 3, n): c_i, c_i A, c_i A^2
    X = B.copy()
    g0 = C @ X
    dg0 = CA @ X
    t = 0.0
    steps = 0
    h_current = -1.0
    phi = gam_c = None
    tail = _tail_bound(X, alphas, P)
    while True:
        active = mags[sigma * t < _FADE]
        omega = float(active.max()) if active.size else float(mags[np.argmin(sigma)])
        h = 1.0 / (_STEPS_PER_RADIAN * omega)
        if h != h_current:
            phi, gam = zoh_matrices(A, np.eye(n), h)
            gam_c = C @ gam
            h_current = h
        X1 = phi @ X
        g1 = C @ X1
        dg1 = CA @ X1
        total = gam_c @ X
        change = g0 * g1 < 0.0
        extremum = (~change) & (dg0 * dg1 < 0.0)
        events = change | extremum
        if events.any():
            integ += np.where(events, 0.0, np.abs(total))
            for i, j in zip(*np.nonzero(events)):
                entry = _Entry(A, deriv_rows[i], X[:, j])
                integ[i, j] += _abs_integral_with_events(
                    entry,
                    h,
                    float(g0[i, j]),
                    float(g1[i, j]),
                    float(dg0[i, j]),
                    float(dg1[i, j]),
                    float(total[i, j]),
                    bool(change[i, j]),
                )
        else:
            integ += np.abs(total)
        X, g0, dg0 = X1, g1, dg1
        t += h
        steps += 1
        if steps % _CHECK_EVERY == 0:
            tail = _tail_bound(X, alphas, P)
            rows = integ.sum(axis=1) + feed.sum(axis=1)
            if tail.sum(axis=1).max() <= 0.5 * rtol * rows.max():
                break
        if steps >= max_steps:
            raise ValidationError(
                describe(
                    "system",
                    f"a system whose impulse response needs at most max_steps={max_steps} "
                    "exact steps",
                    f"tail bound {tail.sum(axis=1).max():.3g} still above the "
                    f"tolerance at t={t:.6g}",
                    hint="raise max_steps or loosen rtol",
                )
            )
    rows = integ.sum(axis=1) + feed.sum(axis=1)
    return L1NormDetails(float(rows.max()), rows, integ, feed, tail, t, steps, rtol)


def l1_norm(system, *, rtol: float = 1e-6, max_steps: int = 1_000_000) -> float:
    """L1 norm ``max_i sum_j (integral_0^inf |g_ij(t)| dt + |D_ij|)`` of a stable LTI system.

    Accepts l1coord :class:`~l1coord.lti.StateSpace` and
    :class:`~l1coord.lti.TransferFunction`, ``scipy.signal.lti`` objects and
    python-control systems.  The result is within relative error ``rtol`` of the
    exact norm; see :func:`l1_norm_details` for the method (exact stepping of the
    impulse response, exact integrals between its zeros, rigorous tail bound), the
    tolerance and the parts of the norm.

    Parameters
    ----------
    system : LTI system
        Stable, proper, continuous time, SISO or MIMO.
    rtol : float, optional
        Relative tolerance (default ``1e-6``).
    max_steps : int, optional
        Work limit, see :func:`l1_norm_details`.

    Returns
    -------
    float

    Raises
    ------
    ValidationError
        Unstable (poles named in the message) or improper system, bad ``rtol``.
    ParameterTypeError
        ``system`` is not an LTI system.

    Examples
    --------
    >>> from l1coord.l1 import l1_norm
    >>> from l1coord.lti import TransferFunction
    >>> round(l1_norm(TransferFunction([1.0], [1.0, 2.0])), 6)
    0.5
    """
    return l1_norm_details(system, rtol=rtol, max_steps=max_steps).norm
