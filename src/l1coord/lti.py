"""Linear time-invariant systems: state-space and transfer-function objects.

These are the descriptions that filters, the L1 norm and the design checks work on.
Every function of l1coord that accepts an LTI system converts it with
:func:`as_state_space`, the one conversion point, which accepts

* l1coord's :class:`StateSpace` and :class:`TransferFunction`;
* continuous-time SciPy systems (``scipy.signal.lti``: ``StateSpace``,
  ``TransferFunction``, ``ZerosPolesGain``);
* python-control systems (``control.StateSpace`` and ``control.TransferFunction``,
  SISO or MIMO) with ``dt = 0`` (continuous time) or ``dt = None`` (unspecified
  timebase, as python-control gives static gains), and any object with the attributes
  ``A, B, C, D`` (and optionally ``dt``).

Discrete-time systems (``scipy.signal.dlti``, python-control systems with ``dt > 0`` or
``dt = True``) are refused with a :class:`~l1coord.errors.ParameterTypeError`: every
design in l1coord is in continuous time.

The other way, :meth:`StateSpace.to_scipy` and :meth:`StateSpace.to_control` (and the
same methods of :class:`TransferFunction`) return SciPy and python-control objects.
python-control is optional: it is imported only by ``to_control`` (install it with
``pip install 'l1coord[control]'``); converting python-control objects *in* needs no
import.
"""

from __future__ import annotations

import functools
import numbers
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from ._optional import require
from ._validate import as_array
from .errors import L1CoordError, ParameterTypeError, ShapeError, ValidationError, describe

if TYPE_CHECKING:
    import control
    import scipy.signal

__all__ = ["StateSpace", "TransferFunction", "as_state_space", "expm", "zoh_matrices"]


@functools.lru_cache(maxsize=1024)
def _expm_of(shape: tuple, data: bytes) -> np.ndarray:
    out = scipy.linalg.expm(np.frombuffer(data, dtype=np.float64).reshape(shape))
    out.setflags(write=False)
    return out


def expm(M: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm`` of a float64 matrix, remembered by value (read-only result).

    The same few matrices (``A_m h``, ``A_m T_s``, a filter's ``k W h``) are
    exponentiated once per agent when a group of thousands of agents shares one
    design; equal inputs give the same bits, so the result is reused.
    """
    M = np.ascontiguousarray(M, dtype=np.float64)
    return _expm_of(M.shape, M.tobytes())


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
    E = expm(M)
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
        A = as_array("A", self.A)
        if A.ndim < 2:
            A = np.atleast_2d(A)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ShapeError(describe("A", "a square matrix", f"shape {A.shape}"))
        n = A.shape[0]
        D = None if self.D is None else as_array("D", self.D)
        if D is not None and D.ndim < 2:
            D = np.atleast_2d(D)
        if n == 0:  # a pure gain: sizes come from D, and B and C (or None) are ignored
            D0 = np.zeros((0, 0)) if D is None else D
            B = np.zeros((0, D0.shape[1]))
            C = np.zeros((D0.shape[0], 0))
        else:
            B = as_array("B", self.B)
            C = as_array("C", self.C)
            # a vector B is one input column, a vector C one output row
            B = _as_matrix("B", B, n, column=True)
            C = _as_matrix("C", C, n, column=False)
        if B.shape[0] != n:
            raise ShapeError(describe("B", f"{n} rows (as A)", f"shape {B.shape}"))
        if C.shape[1] != n:
            raise ShapeError(describe("C", f"{n} columns (as A)", f"shape {C.shape}"))
        D = as_array(
            "D",
            np.zeros((C.shape[0], B.shape[1])) if D is None else D,
            shape=(C.shape[0], B.shape[1]),
        )
        for key, val in (("A", A), ("B", B), ("C", C), ("D", D)):
            val = np.ascontiguousarray(val, dtype=np.float64)
            val.setflags(write=False)
            object.__setattr__(self, key, val)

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

    def frequency_response(self, omega: ArrayLike) -> np.ndarray:
        """``G(j omega)`` with shape ``(len(omega), p, m)``."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        eye = np.eye(self.n_states)
        out = np.empty((omega.size, self.n_outputs, self.n_inputs), complex)
        for i, w in enumerate(omega):
            out[i] = self.C @ np.linalg.solve(1j * w * eye - self.A, self.B) + self.D
        return out

    # -- conversion ----------------------------------------------------------------------
    def to_scipy(self) -> scipy.signal.StateSpace:
        """This system as a continuous-time ``scipy.signal.StateSpace`` (copies of A, B, C, D)."""
        signal = _signal()
        return signal.StateSpace(self.A.copy(), self.B.copy(), self.C.copy(), self.D.copy())

    def to_control(self) -> control.StateSpace:
        """This system as a continuous-time python-control ``StateSpace`` (``dt = 0``).

        Raises
        ------
        OptionalDependencyError
            When python-control is not installed (``pip install 'l1coord[control]'``).
        """
        control = require("control", "StateSpace.to_control")
        return control.ss(self.A.copy(), self.B.copy(), self.C.copy(), self.D.copy(), dt=0)

    @classmethod
    def from_scipy(cls, system: scipy.signal.lti) -> StateSpace:
        """Convert a continuous-time ``scipy.signal.lti`` object (any of its three forms).

        Raises
        ------
        ParameterTypeError
            For a discrete-time ``scipy.signal.dlti`` or an object that is not a SciPy
            LTI system.
        ValidationError
            For an improper transfer function.
        """
        signal = sys.modules.get("scipy.signal")  # no SciPy system exists before it is imported
        if signal is None or not isinstance(system, (signal.lti, signal.dlti)):
            raise ParameterTypeError(
                describe("system", "a scipy.signal.lti object", type(system).__name__)
            )
        return as_state_space(system)

    @classmethod
    def from_control(cls, system: control.StateSpace | control.TransferFunction) -> StateSpace:
        """Convert a continuous-time python-control ``StateSpace`` or ``TransferFunction``.

        SISO and MIMO; a MIMO transfer function is realised entry by entry (see
        :func:`as_state_space`).  python-control need not be importable for this.

        Raises
        ------
        ParameterTypeError
            For a discrete-time system (``dt > 0`` or ``dt = True``) or an object that is
            not a python-control LTI system.
        """
        if not _is_control(system):
            raise ParameterTypeError(
                describe(
                    "system",
                    "a python-control StateSpace or TransferFunction",
                    type(system).__name__,
                )
            )
        return as_state_space(system)

    def __matmul__(self, other: StateSpace) -> StateSpace:
        """Series connection ``self(s) @ other(s)`` (``other`` first)."""
        other = as_state_space(other, name="other")
        if other.n_outputs != self.n_inputs:
            raise ShapeError(describe("other", f"{self.n_inputs} outputs", other.n_outputs))
        n1, n2 = other.n_states, self.n_states
        A = np.block([[other.A, np.zeros((n1, n2))], [self.B @ other.C, self.A]])
        B = np.vstack([other.B, self.B @ other.D])
        C = np.hstack([self.D @ other.C, self.C])
        return StateSpace(A, B, C, self.D @ other.D)

    def __sub__(self, other: StateSpace) -> StateSpace:
        other = as_state_space(other, name="other")
        if (other.n_inputs, other.n_outputs) != (self.n_inputs, self.n_outputs):
            raise ShapeError(
                describe(
                    "other",
                    f"{self.n_outputs}x{self.n_inputs} system",
                    f"{other.n_outputs}x{other.n_inputs}",
                )
            )
        A = scipy.linalg.block_diag(self.A, other.A)
        return StateSpace(
            A, np.vstack([self.B, other.B]), np.hstack([self.C, -other.C]), self.D - other.D
        )


@dataclass(frozen=True, eq=False)
class TransferFunction:
    """SISO transfer function ``num(s)/den(s)``, coefficients in descending powers of ``s``."""

    num: np.ndarray
    den: np.ndarray

    def __post_init__(self):
        num = np.trim_zeros(np.atleast_1d(as_array("num", self.num)), "f")
        den = np.trim_zeros(np.atleast_1d(as_array("den", self.den)), "f")
        for key, arr in (("num", num), ("den", den)):
            if arr.ndim != 1:
                raise ShapeError(
                    describe(
                        key,
                        "a 1-D array of coefficients (SISO)",
                        f"shape {arr.shape}",
                        hint="a MIMO system is a StateSpace",
                    )
                )
        if den.size == 0:
            raise ValidationError(describe("den", "a nonzero polynomial", self.den))
        if num.size == 0:
            num = np.zeros(1)
        if num.size > den.size:
            raise ValidationError(
                describe(
                    "num",
                    f"degree at most {den.size - 1} (a proper transfer function)",
                    f"degree {num.size - 1}",
                )
            )
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)

    def to_state_space(self) -> StateSpace:
        """Controllable-canonical realisation (:func:`scipy.signal.tf2ss`); a constant
        ``num/den`` is a pure gain with no state."""
        if self.den.size == 1:
            return StateSpace(
                np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[self.num[-1] / self.den[0]]]
            )
        A, B, C, D = _signal().tf2ss(self.num, self.den)
        return StateSpace(A, B, C, D)

    def to_scipy(self) -> scipy.signal.TransferFunction:
        """This transfer function as a continuous-time ``scipy.signal.TransferFunction``."""
        return _signal().TransferFunction(self.num.copy(), self.den.copy())

    def to_control(self) -> control.TransferFunction:
        """This transfer function as a continuous-time python-control ``TransferFunction``.

        Raises
        ------
        OptionalDependencyError
            When python-control is not installed (``pip install 'l1coord[control]'``).
        """
        control = require("control", "TransferFunction.to_control")
        return control.tf(self.num.copy(), self.den.copy(), dt=0)


def _as_matrix(name: str, arr: np.ndarray, n: int, *, column: bool) -> np.ndarray:
    """``B`` (``column=True``, shape ``(n, m)``) or ``C`` (shape ``(p, n)``) from an array;
    a vector of length ``n`` is one column of ``B`` or one row of ``C``."""
    if arr.size == 0:
        return np.zeros((n, 0)) if column else np.zeros((0, n))
    if arr.ndim <= 1:
        if arr.size != n:
            raise ShapeError(
                describe(
                    name,
                    f"a vector of length {n} or a matrix with {n} "
                    f"{'rows' if column else 'columns'} (as A)",
                    f"shape {arr.shape}",
                )
            )
        return arr.reshape((n, 1) if column else (1, n))
    if arr.ndim != 2:
        raise ShapeError(describe(name, "a matrix", f"shape {arr.shape}"))
    return arr


def _is_control(system) -> bool:
    """True for python-control's LTI objects, recognised without importing python-control."""
    return any(
        k.__module__.split(".")[0] == "control" and k.__name__ == "LTI"
        for k in type(system).__mro__
    )


def _continuous_dt(system, name: str) -> None:
    """Refuse a python-control (or duck-typed) system whose ``dt`` marks discrete time."""
    dt = getattr(system, "dt", 0)
    if dt is None or (not isinstance(dt, bool) and dt == 0):
        return
    raise ParameterTypeError(
        describe(
            name,
            "a continuous-time system (dt = 0)",
            f"a discrete-time {type(system).__name__} with dt={dt!r}",
            hint="l1coord designs are in continuous time; convert with an inverse "
            "discretisation (e.g. python-control's d2c) if that is what you mean",
        )
    )


def _signal():
    """``scipy.signal``, imported on first use (it takes longer to import than the rest)."""
    import scipy.signal

    return scipy.signal


def _improper(name: str, detail: str) -> ValidationError:
    return ValidationError(
        describe(name, "a proper system (numerator degree at most the denominator degree)", detail)
    )


def _from_scipy(system, name: str) -> StateSpace:
    if not isinstance(system, _signal().StateSpace):
        tf = system.to_tf()
        num = np.atleast_2d(tf.num)
        den = np.trim_zeros(np.atleast_1d(tf.den), "f")
        num_deg = max((np.trim_zeros(row, "f").size - 1 for row in num), default=-1)
        if num_deg > den.size - 1:
            raise _improper(name, f"numerator degree {num_deg}, denominator degree {den.size - 1}")
    try:
        ss = system.to_ss()
    except ValueError as exc:
        raise ValidationError(describe(name, "a valid LTI system", str(exc))) from None
    return StateSpace(ss.A, ss.B, ss.C, ss.D)


def _tf_entries(system, name: str) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """The ``(num, den)`` pairs of a transfer-function matrix, ``entries[i][j]`` for output
    ``i`` and input ``j`` (python-control's ``num[i][j]`` layout; a flat SISO ``num`` and
    ``den`` is one entry)."""
    num, den = system.num, system.den
    if _is_flat(num) and _is_flat(den):
        return [[(num, den)]]
    rows = []
    for i in range(len(num)):
        if len(num[i]) != len(num[0]) or len(den[i]) != len(num[i]):
            raise ShapeError(
                describe(
                    name,
                    "a transfer-function matrix with as many "
                    "numerators as denominators in every row",
                    f"row {i}",
                )
            )
        rows.append([(num[i][j], den[i][j]) for j in range(len(num[i]))])
    return rows


def _is_flat(coeffs) -> bool:
    """True for a flat sequence of numbers (one polynomial), False for nested ones."""
    try:
        return all(
            isinstance(c, (numbers.Number, np.generic))
            or (isinstance(c, np.ndarray) and c.ndim == 0)
            for c in coeffs
        )
    except TypeError:  # not iterable
        return False


def _from_tf_matrix(system, name: str) -> StateSpace:
    """Realise a (MIMO) transfer-function matrix entry by entry.

    Each nonzero entry ``g_ij = n_ij / d_ij`` gets its controllable-canonical realisation
    ``(A_ij, b_ij, c_ij, d_ij)``, driven by input ``j`` and summed into output ``i``: the
    realisation has ``sum deg d_ij`` states (not minimal when entries share poles) and
    exactly the given transfer-function matrix; its poles are the roots of the
    denominators of the nonzero entries.
    """
    entries = _tf_entries(system, name)
    p, m = len(entries), len(entries[0]) if entries else 0
    blocks, cols, rows = [], [], []
    D = np.zeros((p, m))
    for i in range(p):
        for j in range(m):
            num_ij, den_ij = entries[i][j]
            label = f"{name}[{i}, {j}]" if (p, m) != (1, 1) else name
            num_ij = np.trim_zeros(as_array(f"{label} numerator", np.ravel(num_ij)), "f")
            den_ij = np.trim_zeros(as_array(f"{label} denominator", np.ravel(den_ij)), "f")
            if den_ij.size == 0:
                raise ValidationError(describe(label, "a nonzero denominator", "zero"))
            if num_ij.size > den_ij.size:
                raise _improper(
                    label,
                    f"numerator degree {num_ij.size - 1}, denominator degree {den_ij.size - 1}",
                )
            tf = TransferFunction(num_ij, den_ij)
            if not np.any(tf.num):
                continue
            ss = tf.to_state_space()
            D[i, j] = ss.D[0, 0]
            if ss.n_states:
                blocks.append(ss.A)
                cols.append((j, ss.B[:, 0]))
                rows.append((i, ss.C[0]))
    n = sum(b.shape[0] for b in blocks)
    A = scipy.linalg.block_diag(*blocks) if blocks else np.zeros((0, 0))
    B, C = np.zeros((n, m)), np.zeros((p, n))
    k = 0
    for blk, (j, b), (i, c) in zip(blocks, cols, rows):
        size = blk.shape[0]
        B[k : k + size, j] = b
        C[i, k : k + size] = c
        k += size
    return StateSpace(A, B, C, D)


def as_state_space(system: Any, *, name: str = "system") -> StateSpace:
    """Convert any accepted LTI description to :class:`StateSpace` (the one conversion point).

    Parameters
    ----------
    system : StateSpace, TransferFunction, scipy.signal.lti or python-control system
        See the module docstring for what is accepted.  A python-control MIMO transfer
        function is realised entry by entry (each nonzero entry ``n_ij/d_ij`` in
        controllable canonical form, driven by input ``j``, summed into output ``i``):
        exactly the given matrix, ``sum deg d_ij`` states, not minimal when entries
        share poles.
    name : str
        Argument name used in error messages.

    Returns
    -------
    StateSpace

    Raises
    ------
    ParameterTypeError
        For a discrete-time system or an object that is not an LTI system.
    ValidationError
        For an improper transfer function (and the checks of :class:`StateSpace`).

    Examples
    --------
    >>> import scipy.signal
    >>> from l1coord.lti import as_state_space
    >>> round(as_state_space(scipy.signal.lti([2.0], [1.0, 3.0])).dc_gain().item(), 6)
    0.666667
    """
    if isinstance(system, StateSpace):
        return system
    if isinstance(system, TransferFunction):
        return system.to_state_space()
    signal = sys.modules.get("scipy.signal")  # no SciPy system exists before it is imported
    if signal is not None and isinstance(system, signal.dlti):
        raise ParameterTypeError(
            describe(
                name,
                "a continuous-time system",
                f"a discrete-time {type(system).__name__} with dt={system.dt!r}",
            )
        )
    if signal is not None and isinstance(system, signal.lti):
        return _from_scipy(system, name)
    if all(hasattr(system, k) for k in ("A", "B", "C", "D")):  # python-control StateSpace
        _continuous_dt(system, name)
        return StateSpace(*(as_array(f"{name}.{k}", getattr(system, k)) for k in "ABCD"))
    if hasattr(system, "num") and hasattr(system, "den"):  # python-control TransferFunction
        _continuous_dt(system, name)
        try:
            return _from_tf_matrix(system, name)
        except L1CoordError:
            raise
        except (TypeError, ValueError, IndexError) as exc:
            raise ParameterTypeError(
                describe(
                    name,
                    "a transfer function with numerator and denominator coefficients",
                    type(system).__name__,
                    hint=str(exc),
                )
            ) from None
    raise ParameterTypeError(
        describe(
            name,
            "an l1coord StateSpace/TransferFunction, a scipy.signal.lti or a python-control system",
            type(system).__name__,
        )
    )
