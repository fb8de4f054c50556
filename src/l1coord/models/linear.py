"""Linear plants ``x' = A x + B u + c`` with an exact zero-order-hold stepper.

Used as the predictor's own model in tests (no uncertainty, constant sigma)
and as a plant for linear designs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .._validate import as_array, as_vector
from ..errors import ShapeError, describe
from ..lti import zoh_matrices
from ..sim.codegen import Kernel
from .base import AbstractPlant, selected_output_kernel

__all__ = ["LinearPlant", "linear_derivative", "linear_exact_step"]


@njit
def _affine(x, u, p, out):
    """``out = A x + B u + c`` with ``p = (n, m, A.ravel(), B.ravel(), c)``."""
    n = int(p[0])
    m = int(p[1])
    oa = 2
    ob = oa + n * n
    oc = ob + n * m
    for i in range(n):
        s = p[oc + i]
        for j in range(n):
            s += p[oa + i * n + j] * x[j]
        for j in range(m):
            s += p[ob + i * m + j] * u[j]
        out[i] = s


def linear_derivative(t, x, u, p, dx):
    """``dx = A x + B u + c`` with ``p = (n, m, A.ravel(), B.ravel(), c)``."""
    _affine(x, u, p, dx)


def linear_exact_step(t, x, u, p, h, xnew):
    """Exact step with ``u`` held: ``x+ = Ad x + Bd u + cd``, ``p = (n, m, Ad, Bd, cd)``."""
    _affine(x, u, p, xnew)


@dataclass(frozen=True, eq=False)
class LinearPlant(AbstractPlant):
    """``x' = A x + B u + c``, output ``y = x[output_index]``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    c : (n,) array_like, optional
        Constant input (a constant disturbance), zero by default.
    output_index : tuple of int, optional
        Measured states, all by default.
    x0 : (n,) array_like, optional
    """

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray | None = None
    output_index: tuple[int, ...] | None = None
    x0: np.ndarray | None = None
    name: str = "linear plant"

    def __post_init__(self):
        A = as_array("A", np.atleast_2d(self.A), ndim=2)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(describe("A", "a square matrix", f"shape {A.shape}"))
        B = as_array(
            "B", np.reshape(self.B, (n, -1)) if np.size(self.B) % n == 0 else self.B, ndim=2
        )
        if B.shape[0] != n:
            raise ShapeError(describe("B", f"{n} rows", f"shape {B.shape}"))
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "c", as_vector("c", np.zeros(n) if self.c is None else self.c, n))
        idx = (
            tuple(range(n))
            if self.output_index is None
            else tuple(int(i) for i in self.output_index)
        )
        if not idx or any(i < 0 or i >= n for i in idx):
            raise ShapeError(describe("output_index", f"indices in 0..{n - 1}", idx))
        object.__setattr__(self, "output_index", idx)
        object.__setattr__(
            self, "x0", as_vector("x0", np.zeros(n) if self.x0 is None else self.x0, n)
        )

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return len(self.output_index)

    @property
    def params(self) -> np.ndarray:
        n, m = self.B.shape
        return np.concatenate([[n, m], self.A.ravel(), self.B.ravel(), self.c])

    def derivative_kernel(self) -> Kernel:
        return Kernel(linear_derivative, role="plant derivative")

    def output_kernel(self) -> Kernel:
        return selected_output_kernel(self.output_index)

    def exact_step_kernel(self) -> Kernel:
        return Kernel(linear_exact_step, role="exact plant step")

    def exact_step_params(self, h: float) -> np.ndarray:
        n, m = self.B.shape
        Ad, Bd = zoh_matrices(self.A, np.hstack([self.B, self.c[:, None]]), h)
        # x+ = Ad x + Bd[:, :m] u + Bd[:, m] * 1, packed as the linear map (A=Ad, B, c)
        return np.concatenate([[n, m], Ad.ravel(), Bd[:, :m].ravel(), Bd[:, m]])
