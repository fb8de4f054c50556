"""Truncated Taylor jets of matrix functions of time (internal).

A *jet* of order ``N`` of a matrix function ``F(t)`` on a grid of ``nt`` times is an
array ``J`` of shape ``(N + 1, nt, r, c)`` with ``J[k] = F^(k)(t)``.  Products follow the
Leibniz rule and the inverse follows from differentiating ``Q Q^-1 = I``; both are exact
operations on the derivatives, so the only approximation in a jet computation is in the
derivatives of the plant data that enter it.
"""

from __future__ import annotations

from math import comb

import numpy as np

__all__ = ["jet_mul", "jet_shift", "jet_inv"]


def jet_mul(left: np.ndarray, right: np.ndarray, order: int) -> np.ndarray:
    """Jet of the product ``L(t) R(t)`` to ``order`` (Leibniz rule).

    ``(L R)^(k) = sum_{i=0}^{k} C(k, i) L^(i) R^(k-i)``.
    """
    if left.shape[0] <= order or right.shape[0] <= order:
        raise ValueError("jet order too low for the requested product")  # internal misuse
    shape = np.broadcast_shapes(left.shape[1:-2], right.shape[1:-2])
    out = np.zeros((order + 1, *shape, left.shape[-2], right.shape[-1]))
    for k in range(order + 1):
        acc = out[k]
        for i in range(k + 1):
            acc += comb(k, i) * (left[i] @ right[k - i])
    return out


def jet_shift(jet: np.ndarray) -> np.ndarray:
    """Jet of the derivative: drop the value, order falls by one."""
    return jet[1:]


def jet_inv(jet: np.ndarray) -> np.ndarray:
    """Jet of ``Y = Q^-1`` from the jet of ``Q``.

    Differentiating ``Q Y = I`` ``r`` times (Leibniz) gives
    ``Y^(r) = -Q^-1 sum_{i=1}^{r} C(r, i) Q^(i) Y^(r-i)``; for ``r = 1`` this is the familiar
    ``(Q^-1)' = -Q^-1 Q' Q^-1``.
    """
    order = jet.shape[0] - 1
    out = np.empty_like(jet)
    out[0] = np.linalg.inv(jet[0])
    for r in range(1, order + 1):
        acc = np.zeros_like(jet[0])
        for i in range(1, r + 1):
            acc += comb(r, i) * (jet[i] @ out[r - i])
        out[r] = -(out[0] @ acc)
    return out
