"""Polynomial transfer matrices and invariant zeros of LTI systems.

Small dense helpers on transfer matrices written as lists of NumPy polynomial
coefficient arrays (highest power first, as :func:`numpy.polymul`): the numerators
of ``C (sI - A)^-1 B`` over its common denominator, determinant and adjugate of a
polynomial matrix, and the invariant zeros of a square system.  They serve the
unmatched compensator ``H_m^-1(s) H_um(s)`` of :class:`l1coord.l1.L1StateFeedback`.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from ._validate import as_array, as_square
from .errors import ShapeError, describe

__all__ = ["POLY_RTOL", "adjugate", "det", "transfer_numerators", "transmission_zeros", "trim"]

#: Relative size below which a polynomial coefficient counts as zero (exact cancellation).
POLY_RTOL = 1e-9


def transmission_zeros(A, B, C, D=None) -> np.ndarray:
    """Invariant (transmission) zeros of a square system ``(A, B, C, D)``.

    The finite generalised eigenvalues of the Rosenbrock pencil

    .. math::  \\begin{bmatrix} A & B\\\\ C & D\\end{bmatrix} - \\lambda
               \\begin{bmatrix} I & 0\\\\ 0 & 0\\end{bmatrix},

    from :func:`scipy.linalg.eigvals`; infinite eigenvalues (``|lambda| > 1e10``
    relative to the data, or non-finite) are dropped.
    """
    A = as_square("A", A)
    n = A.shape[0]
    B = as_array("B", np.reshape(B, (n, -1)), ndim=2)
    C = as_array("C", np.reshape(C, (-1, n)), ndim=2)
    if B.shape[1] != C.shape[0]:
        raise ShapeError(describe("C", f"{B.shape[1]} rows (a square system)", f"shape {C.shape}"))
    p = B.shape[1]
    D = np.zeros((p, p)) if D is None else as_array("D", np.atleast_2d(D), shape=(p, p))
    M = np.block([[A, B], [C, D]])
    N = scipy.linalg.block_diag(np.eye(n), np.zeros((p, p)))
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = scipy.linalg.eigvals(M, N)
    scale = 1e10 * max(1.0, float(np.abs(M).max()))
    return lam[np.isfinite(lam) & (np.abs(lam) < scale)]


def trim(p: np.ndarray, scale: float) -> np.ndarray:
    """``p`` without leading coefficients below ``POLY_RTOL * scale`` (exact cancellations)."""
    p = np.atleast_1d(np.asarray(p, dtype=float))
    nz = np.flatnonzero(np.abs(p) > POLY_RTOL * scale)
    return p[nz[0] :] if nz.size else np.zeros(1)


def transfer_numerators(A, B, C) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """Numerators ``N[i][j]`` and the common denominator of ``C (sI - A)^-1 B``."""
    p, q = C.shape[0], B.shape[1]
    N = [[None] * q for _ in range(p)]
    den = np.poly(A)
    import scipy.signal  # slow to import: loaded on first use

    for j in range(q):
        with warnings.catch_warnings():  # leading zeros of strictly proper entries
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            num, _ = scipy.signal.ss2tf(A, B, C, np.zeros((p, q)), input=j)
        num = np.atleast_2d(num)
        for i in range(p):
            N[i][j] = num[i]
    return N, den


def det(M: list[list[np.ndarray]]) -> np.ndarray:
    """Determinant of a polynomial matrix by Laplace expansion (cost O(m!), small m)."""
    m = len(M)
    if m == 1:
        return M[0][0]
    out = np.zeros(1)
    for j in range(m):
        minor = [row[:j] + row[j + 1 :] for row in M[1:]]
        term = np.polymul(M[0][j], det(minor))
        out = np.polyadd(out, term if j % 2 == 0 else -term)
    return out


def adjugate(M: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    """Adjugate of a polynomial matrix (cofactors by :func:`det`)."""
    m = len(M)
    if m == 1:
        return [[np.ones(1)]]
    adj = [[None] * m for _ in range(m)]
    for i in range(m):
        for j in range(m):
            minor = [row[:j] + row[j + 1 :] for k, row in enumerate(M) if k != i]
            c = det(minor)
            adj[j][i] = c if (i + j) % 2 == 0 else -c
    return adj
