"""``Phi(T) = integral_0^T e^(A (T - tau)) d tau`` of the piecewise-constant adaptive law."""

from __future__ import annotations

import numpy as np

from .._validate import as_square, positive
from ..errors import ValidationError, describe
from ..lti import expm

__all__ = ["phi", "phi_inverse"]


def phi(A, T: float) -> np.ndarray:
    """``Phi(T) = integral_0^T e^(A (T - tau)) d tau`` (below eq. 2.3.2).

    Computed as the top-right block of ``expm([[A, I], [0, 0]] T)``, which is
    valid for every square ``A``, singular ones included (for nonsingular
    ``A`` it equals ``A^-1 (e^(A T) - I)``).

    Parameters
    ----------
    A : (n, n) array_like
    T : float
        Positive adaptation period.
    """
    A = as_square("A", A)
    T = positive("T", T)
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = A * T
    M[:n, n:] = np.eye(n) * T
    return expm(M)[:n, n:].copy()


def phi_inverse(A, T: float, *, rcond: float = 1e-13) -> np.ndarray:
    """``Phi(T)^-1``, refusing a (numerically) singular ``Phi(T)``.

    ``Phi(T)`` is singular exactly when ``A`` has an eigenvalue ``2 pi j k / T``
    with ``k != 0``; the check compares the smallest singular value with
    ``rcond`` times the larger of the largest one and ``T`` (``Phi(T) = T I``
    for ``A = 0``), so a ``Phi`` that vanishes altogether is refused too.
    """
    P = phi(A, T)
    sv = np.linalg.svd(P, compute_uv=False)
    if sv[-1] <= rcond * max(sv[0], float(T)):
        raise ValidationError(
            describe(
                "A",
                f"a matrix with Phi(T={T!r}) invertible",
                f"Phi with singular values {sv.tolist()}",
                hint="A has an eigenvalue 2*pi*j*k/T; change T",
            )
        )
    return np.linalg.inv(P)
