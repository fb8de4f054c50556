"""The filter requirements of the state-feedback L1 laws.

Both laws of :mod:`l1coord.l1.state_feedback` and
:mod:`l1coord.l1.projection_state_feedback` close ``D(s)`` around the input gain:
``C(s) = omega K D(s) (I + omega K D(s))^-1`` must be strictly proper, stable and
have ``C(0) = I`` for every ``omega`` of the known range (E. Xargay, N. Hovakimyan
and C. Cao, Proc. ACC 2010; Hovakimyan and Cao, *L1 Adaptive Control Theory*, SIAM 2010).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import as_square, positive, positive_int
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..lti import StateSpace, as_state_space

__all__ = [
    "FilterCheck",
    "check_filter_requirements",
    "closed_filter",
    "gain_matrix",
    "integrator",
    "omega_interval",
]


@dataclass(frozen=True)
class FilterCheck:
    """Result of :func:`check_filter_requirements`.

    Attributes
    ----------
    omegas : tuple of float
        Input gains at which ``C(s)`` was checked (a grid including both endpoints).
    max_pole_real : float
        Largest real part of a pole of ``C(s)`` over the grid (``< 0`` when stable).
    worst_omega : float
        Gain at which ``max_pole_real`` occurs.
    max_dc_error : float
        ``max_omega ||C(0) - I||_max``.
    """

    omegas: tuple
    max_pole_real: float
    worst_omega: float
    max_dc_error: float

    @property
    def satisfied(self) -> bool:
        return self.max_pole_real < 0.0 and self.max_dc_error <= 1e-8

    def __str__(self) -> str:
        return (
            f"C(s) = omega K D(s)(I + omega K D(s))^-1 on {len(self.omegas)} gains in "
            f"[{self.omegas[0]:g}, {self.omegas[-1]:g}]: max pole real part "
            f"{self.max_pole_real:.6g} (at omega = {self.worst_omega:g}), max |C(0) - I| "
            f"{self.max_dc_error:.3g}"
        )


def integrator(m: int) -> StateSpace:
    """``D(s) = I/s`` with ``m`` channels."""
    return StateSpace(np.zeros((m, m)), np.eye(m), np.eye(m))


def closed_filter(K: np.ndarray, D: StateSpace, omega: float) -> StateSpace:
    """``C_omega(s) = omega K D (I + omega K D)^-1`` in state space.

    With ``D = C_D (sI - A_D)^-1 B_D`` (strictly proper) and ``e = v - omega K D e``:
    ``xi' = (A_D - omega B_D K C_D) xi + B_D v``, output ``omega K C_D xi``.
    """
    A = D.A - omega * D.B @ K @ D.C
    return StateSpace(A, D.B, omega * K @ D.C)


def check_filter_requirements(K, D, omega_range, *, n_grid: int = 101) -> FilterCheck:
    """Check ``C(s) = omega K D(s) (I + omega K D(s))^-1`` over ``omega in [lo, hi]``.

    Requirements (Xargay, Hovakimyan and Cao 2010): ``D(s)`` strictly proper (so
    ``C(s)`` is), ``C(s)`` stable and ``C(0) = I`` for every input gain ``omega`` of the
    known range.  The gains checked are ``n_grid`` evenly spaced points of
    ``[lo, hi]`` (both endpoints included); the poles are the eigenvalues of
    ``A_D - omega B_D K C_D`` (so a non-minimal realisation of ``D`` is judged by its
    own modes).

    Parameters
    ----------
    K : (m, m) array_like or float
        Filter gain.
    D : LTI system
        ``m x m`` strictly proper ``D(s)``.
    omega_range : (float, float)
        ``0 < lo <= hi``.
    n_grid : int
        Number of gains on the grid (at least 2 unless ``lo == hi``).

    Raises
    ------
    ValidationError
        When ``D`` is not strictly proper, or ``C(s)`` is unstable or has ``C(0) != I``
        at some checked gain (the message names the gain).
    """
    D = as_state_space(D, name="D")
    m = D.n_inputs
    K = gain_matrix("K", K, m)
    lo, hi = omega_interval(omega_range)
    if D.n_outputs != m:
        raise ShapeError(describe("D", "a square m x m system", f"{D.n_outputs}x{m}"))
    if np.any(D.D != 0):
        raise ValidationError(
            describe("D", "a strictly proper D(s) (zero feed-through)", f"D = {D.D.tolist()}")
        )
    n_grid = positive_int("n_grid", n_grid)
    omegas = np.linspace(lo, hi, max(n_grid, 2)) if hi > lo else np.array([lo])
    worst, w_worst, dc_err = -np.inf, lo, 0.0
    for w in omegas:
        cw = closed_filter(K, D, float(w))
        re = float(np.max(np.linalg.eigvals(cw.A).real))
        if re > worst:
            worst, w_worst = re, float(w)
        if re < 0:
            dc_err = max(dc_err, float(np.max(np.abs(cw.dc_gain() - np.eye(m)))))
    chk = FilterCheck(tuple(float(w) for w in omegas), worst, w_worst, dc_err)
    if worst >= 0:
        raise ValidationError(
            describe(
                "K",
                "a filter C(s) = omega K D(s)(I + omega K D(s))^-1 stable for every omega "
                f"in [{lo:g}, {hi:g}]",
                f"a pole with real part {worst:.6g} at omega = {w_worst:g}",
                hint="change K or D(s), or narrow omega_range",
            )
        )
    if dc_err > 1e-8:
        raise ValidationError(
            describe(
                "D",
                "C(0) = I (D(s) with an integrator on every channel, e.g. D(s) = I/s)",
                f"max |C(0) - I| = {dc_err:.3g}",
            )
        )
    return chk


def gain_matrix(name: str, value, m: int) -> np.ndarray:
    """A positive number as ``value I``, or an ``m x m`` matrix."""
    if np.ndim(value) == 0 and not isinstance(value, (bool, np.bool_)):
        try:
            return positive(name, float(value)) * np.eye(m)
        except TypeError:
            raise ParameterTypeError(describe(name, "a number or an m x m matrix", value)) from None
    return as_square(name, value, m)


def omega_interval(value) -> tuple[float, float]:
    """``(lo, hi)`` with ``0 < lo <= hi``, the known range of the input gain."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            describe("omega_range", "a pair (lo, hi) of numbers", value)
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValidationError(describe("omega_range", "0 < lo <= hi (finite, known sign)", value))
    return lo, hi
