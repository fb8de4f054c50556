"""Linear time-invariant systems: state-space and transfer-function objects.

These are the descriptions that filters, the L1 norm and the design checks work
on.  :func:`as_state_space` also accepts SciPy LTI objects and python-control
systems (duck-typed, so python-control is not a dependency).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from ._validate import as_array
from .errors import ParameterTypeError, ShapeError, ValidationError, describe

__all__ = ["StateSpace", "TransferFunction", "as_state_space", "zoh_matrices"]


def zoh_matrices(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x' = A x + B u`` over a step ``h``.

    Returns ``(Ad, Bd)`` with ``Ad = e^(A h)`` and ``Bd = integral_0^h e^(A s) ds B``,
    both read off the exponential of the augmented matrix ``[[A, B], [0, 0]] h``,
    which is valid for any square ``A`` (singular ones included).
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n].copy(), E[:n, n:].copy()


@dataclass(frozen=True, eq=False)
class StateSpace:
    """Continuous-time LTI system ``x' = A x + B u``, ``y = C x + D u``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    C : (p, n) array_like
    D : (p, m) array_like, optional
        Feed-through, zero by default.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray | None = None

    def __post_init__(self):
        A = as_array("A", np.atleast_2d(self.A), ndim=2)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(describe("A", "a square matrix", f"shape {A.shape}"))
        if n == 0:  # a pure gain: sizes come from D
            D0 = np.atleast_2d(np.zeros((0, 0)) if self.D is None else self.D)
            B = as_array("B", np.zeros((0, D0.shape[1])), ndim=2)
            C = as_array("C", np.zeros((D0.shape[0], 0)), ndim=2)
        else:
            B = as_array("B", np.reshape(self.B, (n, -1)) if np.size(self.B)
                         else np.zeros((n, 0)), ndim=2)
            C = as_array("C", np.reshape(self.C, (-1, n)), ndim=2)
        if B.shape[0] != n:
            raise ShapeError(describe("B", f"{n} rows (as A)", f"shape {B.shape}"))
        if C.shape[1] != n:
            raise ShapeError(describe("C", f"{n} columns (as A)", f"shape {C.shape}"))
        D = np.zeros((C.shape[0], B.shape[1])) if self.D is None else np.atleast_2d(self.D)
        D = as_array("D", D, shape=(C.shape[0], B.shape[1]))
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.n_states else np.zeros(0, complex)

    def is_stable(self) -> bool:
        """True when every pole has negative real part."""
        return bool(np.all(self.poles().real < 0))

    def dc_gain(self) -> np.ndarray:
        """``G(0) = D - C A^-1 B`` (requires a nonsingular ``A``)."""
        if self.n_states == 0:
            return self.D.copy()
        return self.D - self.C @ np.linalg.solve(self.A, self.B)

    def discretize(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH matrices ``(Ad, Bd)`` over a step ``h`` (see :func:`zoh_matrices`)."""
        return zoh_matrices(self.A, self.B, h)

    def frequency_response(self, omega) -> np.ndarray:
        """``G(j omega)`` with shape ``(len(omega), p, m)``."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        eye = np.eye(self.n_states)
        out = np.empty((omega.size, self.n_outputs, self.n_inputs), complex)
        for i, w in enumerate(omega):
            out[i] = self.C @ np.linalg.solve(1j * w * eye - self.A, self.B) + self.D
        return out

    def __matmul__(self, other: "StateSpace") -> "StateSpace":
        """Series connection ``self(s) @ other(s)`` (``other`` first)."""
        other = as_state_space(other)
        if other.n_outputs != self.n_inputs:
            raise ShapeError(describe("other", f"{self.n_inputs} outputs", other.n_outputs))
        n1, n2 = other.n_states, self.n_states
        A = np.block([[other.A, np.zeros((n1, n2))], [self.B @ other.C, self.A]])
        B = np.vstack([other.B, self.B @ other.D])
        C = np.hstack([self.D @ other.C, self.C])
        return StateSpace(A, B, C, self.D @ other.D)

    def __sub__(self, other: "StateSpace") -> "StateSpace":
        other = as_state_space(other)
        if (other.n_inputs, other.n_outputs) != (self.n_inputs, self.n_outputs):
            raise ShapeError(describe("other", f"{self.n_outputs}x{self.n_inputs} system",
                                      f"{other.n_outputs}x{other.n_inputs}"))
        A = scipy.linalg.block_diag(self.A, other.A)
        return StateSpace(A, np.vstack([self.B, other.B]), np.hstack([self.C, -other.C]),
                          self.D - other.D)


@dataclass(frozen=True, eq=False)
class TransferFunction:
    """SISO transfer function ``num(s)/den(s)``, coefficients in descending powers of ``s``."""

    num: np.ndarray
    den: np.ndarray

    def __post_init__(self):
        num = np.trim_zeros(as_array("num", np.atleast_1d(self.num), ndim=1), "f")
        den = np.trim_zeros(as_array("den", np.atleast_1d(self.den), ndim=1), "f")
        if den.size == 0:
            raise ValidationError(describe("den", "a nonzero polynomial", self.den))
        if num.size == 0:
            num = np.zeros(1)
        if num.size > den.size:
            raise ValidationError(describe(
                "num", f"degree at most {den.size - 1} (a proper transfer function)",
                f"degree {num.size - 1}"))
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)

    def to_state_space(self) -> StateSpace:
        A, B, C, D = scipy.signal.tf2ss(self.num, self.den)
        return StateSpace(A, B, C, D)


def as_state_space(system) -> StateSpace:
    """Convert our objects, SciPy LTI objects and python-control systems to :class:`StateSpace`."""
    if isinstance(system, StateSpace):
        return system
    if isinstance(system, TransferFunction):
        return system.to_state_space()
    if isinstance(system, scipy.signal.dlti):
        raise ParameterTypeError(describe("system", "a continuous-time system",
                                          type(system).__name__))
    if isinstance(system, scipy.signal.lti):
        ss = system.to_ss()
        return StateSpace(ss.A, ss.B, ss.C, ss.D)
    if all(hasattr(system, k) for k in ("A", "B", "C", "D")):  # python-control StateSpace
        dt = getattr(system, "dt", 0)
        if dt not in (0, None):
            raise ParameterTypeError(describe("system", "a continuous-time system",
                                              f"dt={dt}"))
        return StateSpace(np.asarray(system.A), np.asarray(system.B), np.asarray(system.C),
                          np.asarray(system.D))
    if hasattr(system, "num") and hasattr(system, "den"):  # python-control TransferFunction
        try:
            import control  # noqa: F401  (only when a python-control object is given)
            ss = control.tf2ss(system)
            return as_state_space(ss)
        except ImportError:  # pragma: no cover
            pass
    raise ParameterTypeError(describe(
        "system", "an l1coord StateSpace/TransferFunction, a scipy.signal.lti or a "
        "python-control system", type(system).__name__))
