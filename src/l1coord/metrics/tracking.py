"""Tracking metrics: errors to a reference or to the desired system (2.2.5), control effort.

All functions take a time vector ``t`` of shape ``(n,)``, in increasing order
(as every recorded run has it), and signals whose first axis is time.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ShapeError, ValidationError, describe

__all__ = [
    "max_abs_error",
    "error_after",
    "peak_abs",
    "control_effort",
    "control_range",
    "signal_range",
    "high_frequency_content",
]


def _pair(t, a, b=None):
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ShapeError(describe("t", "a 1-D time vector", f"shape {t.shape}"))
    a = np.asarray(a, dtype=float)
    if a.shape[0] != t.shape[0]:
        raise ShapeError(describe("signal", f"{t.shape[0]} samples along time", a.shape))
    if b is not None:
        b = np.asarray(b, dtype=float)
        if b.shape != a.shape:
            raise ShapeError(describe("reference signal", f"shape {a.shape}", b.shape))
    return t, a, b


def _window(t, after) -> slice:
    """The samples at ``t >= after`` (the whole record for ``None``) of a sorted record."""
    if after is None:
        return slice(0, t.size)
    start = int(np.searchsorted(t, after, side="left"))
    if start >= t.size:
        raise ValidationError(describe("after", f"a time before the end ({t[-1]:g} s)", after))
    return slice(start, t.size)


def max_abs_error(
    t: ArrayLike, y: ArrayLike, y_ref: ArrayLike, *, after: float | None = None
) -> np.ndarray:
    """Per-channel ``max_{t >= after} |y_i(t) - y_ref_i(t)|`` (the L-infinity tracking error).

    With ``after=None`` the whole record counts.  This is the quantity bounded
    in Theorem 2.3.3 when ``y_ref`` is the desired system's output (2.2.5).
    """
    t, y, y_ref = _pair(t, y, y_ref)
    win = _window(t, after)
    err = np.abs(y[win] - y_ref[win])
    return err.max(axis=0)


def error_after(t: ArrayLike, y: ArrayLike, y_ref: ArrayLike, *, after: float) -> float:
    """``max_i max_{t >= after} |y_i - y_ref_i|``: the worst channel of :func:`max_abs_error`."""
    return float(np.max(max_abs_error(t, y, y_ref, after=after)))


def peak_abs(t: ArrayLike, u: ArrayLike, *, after: float | None = None) -> np.ndarray:
    """Per-channel peak ``max_t |u_i(t)|``."""
    t, u, _ = _pair(t, u)
    return np.abs(u[_window(t, after)]).max(axis=0)


def signal_range(
    t: ArrayLike, x: ArrayLike, *, after: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel ``(min_t x_i, max_t x_i)``."""
    t, x, _ = _pair(t, x)
    sel = x[_window(t, after)]
    return sel.min(axis=0), sel.max(axis=0)


control_range = signal_range


def control_effort(t: ArrayLike, u: ArrayLike) -> np.ndarray:
    """Per-channel energy ``integral |u_i|^2 dt`` (trapezoidal rule on the record)."""
    t, u, _ = _pair(t, u)
    return np.trapezoid(u**2, t, axis=0)


def high_frequency_content(t: ArrayLike, u: ArrayLike, *, cutoff: float) -> np.ndarray:
    """Fraction of each channel's signal energy above ``cutoff`` [rad/s].

    ``sum_{|w_k| > cutoff} |U_k|^2 / sum_k |U_k|^2`` with ``U`` the discrete
    Fourier transform of the mean-removed signal on a uniform record.  A
    smooth control has a value near 0; high-frequency oscillation (as MRAC
    shows at large adaptation gains) drives it towards 1.
    """
    t, u, _ = _pair(t, u)
    if t.size < 4:
        raise ValidationError(describe("t", "at least 4 samples", t.size))
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=0):
        raise ValidationError(describe("t", "uniformly spaced samples", "non-uniform spacing"))
    U = np.fft.rfft(u - u.mean(axis=0), axis=0)
    w = 2 * np.pi * np.fft.rfftfreq(t.size, dt[0])
    power = np.abs(U) ** 2
    total = power.sum(axis=0)
    high = power[w > cutoff].sum(axis=0)
    return np.where(total > 0, high / np.where(total > 0, total, 1.0), 0.0)
