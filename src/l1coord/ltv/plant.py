"""Linear time-varying plants ``x' = A(t) x + B(t) u + d(t)`` and their time derivatives.

The canonical transformation of chapter 3 (dissertation, section 3.2, after Valasek & Olgac
1995) needs many time derivatives of the plant data: for ``n`` states and a single input,
``b`` must be ``2n - 1`` times and ``A`` ``2n - 2`` times continuously differentiable, and
the disturbance cancellation needs ``d`` ``n - 1`` times (for several inputs, ``n`` is replaced
by the largest controllability index).  A plant is described in one of two ways:

* :meth:`LTVPlant.from_sympy`: SymPy expressions in a time symbol; the derivatives are exact
  (SymPy differentiates, the results are lambdified to NumPy).  Non-smooth functions
  (``Abs``, ``Heaviside``, ``Piecewise``, ``sign``, ``floor``, ``Min``/``Max`` ...) and
  undefined functions are refused, and derivatives that are not finite on the evaluation grid
  are reported with the time.
* :meth:`LTVPlant.from_callables`: Python functions of a scalar time; the derivatives come from
  a stated numerical differentiation (:class:`NumericalDifferentiation`), whose accuracy
  degrades with the derivative order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import numpy as np
import sympy

from .._validate import finite_float, positive, positive_int
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe

__all__ = ["NumericalDifferentiation", "SymbolicDerivatives", "LTVPlant", "NON_SMOOTH_FUNCTIONS"]

MatrixFunction = Callable[[float], object]

#: SymPy functions refused on the symbolic path: they are not differentiable everywhere.
NON_SMOOTH_FUNCTIONS: tuple[type, ...] = (
    sympy.Abs,
    sympy.Heaviside,
    sympy.Piecewise,
    sympy.sign,
    sympy.floor,
    sympy.ceiling,
    sympy.frac,
    sympy.Min,
    sympy.Max,
    sympy.DiracDelta,
    sympy.re,
    sympy.im,
    sympy.arg,
    sympy.Mod,
)

_NAMES = ("A", "B", "d")


@lru_cache(maxsize=64)
def _central_weights(half_width: int, order: int) -> np.ndarray:
    """Exact central-difference weights on the offsets ``-M..M`` for derivatives ``0..order``."""
    offsets = list(range(-half_width, half_width + 1))
    table = sympy.calculus.finite_diff.finite_diff_weights(order, offsets, 0)
    return np.array([[float(w) for w in table[k][-1]] for k in range(order + 1)])


@dataclass(frozen=True)
class NumericalDifferentiation:
    r"""A stated numerical differentiation of plant data given as callables.

    Parameters
    ----------
    method : {"central", "cauchy"}
        ``"central"``: central finite differences on the common symmetric stencil
        ``t + j h``, ``j = -M..M``, with exact (rational) weights; the derivative of order
        ``k`` has truncation error of order ``h^p`` with ``p >= accuracy``, and rounding
        error about ``eps * max|f| * S_k / h^k`` with ``S_k`` the sum of the absolute weights
        (see :meth:`rounding_factor`).  Works for any smooth real function.

        ``"cauchy"``: Cauchy's integral formula on the circle ``t + r e^(i theta)`` sampled at
        ``points`` equally spaced angles (the trapezoidal rule, which generalises the
        complex-step derivative to every order):
        ``f^(k)(t) ~ k!/(P r^k) sum_j f(t + r w^j) w^(-jk)``, ``w = e^(2 pi i/P)``.
        The error decays geometrically in ``P`` for functions analytic in a neighbourhood of
        the disc and the rounding error is about ``eps * k! * max|f| / r^k``, so high orders
        stay accurate.  The callables must accept complex ``t`` (write them with NumPy, not
        ``math``) and be real-analytic.
    step : float
        ``h`` of the stencil (central) or radius ``r`` of the circle (cauchy).
    accuracy : int
        Even order ``p >= 2`` of the central stencils (ignored by ``"cauchy"``).
    points : int
        Number ``P`` of points on the circle (ignored by ``"central"``); it must exceed the
        highest derivative order requested.

    Notes
    -----
    The accuracy degrades with the derivative order: with ``"central"``, ``h = 0.05`` and
    ``p = 8`` the rounding factor ``S_k/h^k`` is about ``4e1, 3e3, 7e4, 7e6, 1.4e8`` for
    ``k = 1..5``, i.e. a 5th derivative carries an absolute error of about ``3e-8 max|f|``
    from rounding alone (plus truncation ``O(h^8)``); with ``"cauchy"``, ``r = 0.5`` and
    ``P = 32`` the factors ``k!/r^k`` are ``2, 8, 48, 4e2, 4e3`` (about ``1e-12 max|f|`` at
    ``k = 5``).  The test suite checks the gains of the 3-state example to ``1e-6`` (central)
    and ``1e-9`` (cauchy) relative to the exact path.  The canonical transformation of an
    ``n``-state plant needs ``2n - 1``
    derivatives of ``b``, so for ``n >= 3`` prefer ``"cauchy"`` when the data are analytic.
    """

    method: Literal["central", "cauchy"] = "central"
    step: float = 0.05
    accuracy: int = 8
    points: int = 32

    def __post_init__(self):
        if self.method not in ("central", "cauchy"):
            raise ValidationError(describe("method", "'central' or 'cauchy'", self.method))
        object.__setattr__(self, "step", positive("step", self.step))
        acc = positive_int("accuracy", self.accuracy)
        if acc < 2 or acc % 2:
            raise ValidationError(describe("accuracy", "an even integer >= 2", self.accuracy))
        object.__setattr__(self, "accuracy", acc)
        object.__setattr__(self, "points", positive_int("points", self.points))

    def half_width(self, order: int) -> int:
        """``M`` of the central stencil that gives accuracy ``>= p`` up to derivative ``order``."""
        return max(1, math.ceil((self.accuracy + order - 1) / 2))

    def rounding_factor(self, order: int) -> float:
        """Rounding-error factor of derivative ``order``: error ~ ``eps * max|f| * factor``."""
        if self.method == "central":
            w = _central_weights(self.half_width(order), order)[order]
            return float(np.abs(w).sum() / self.step**order)
        return float(math.factorial(order) / self.step**order)

    def derivatives(
        self, name: str, func: MatrixFunction, shape: tuple[int, ...], times: np.ndarray, order: int
    ) -> np.ndarray:
        """Derivatives ``0..order`` of ``func`` on ``times``: array ``(order + 1, nt, *shape)``."""
        h = self.step
        if self.method == "central":
            half = self.half_width(order)
            weights = _central_weights(half, order)
            offsets = np.arange(-half, half + 1) * h
            vals = np.empty((times.size, offsets.size, *shape))
            for i, t in enumerate(times):
                for j, o in enumerate(offsets):
                    vals[i, j] = _call(name, func, float(t + o), shape)
            out = np.einsum("kj,nj...->kn...", weights, vals)
            scale = h ** -np.arange(order + 1, dtype=float)
            return out * scale.reshape((-1,) + (1,) * (out.ndim - 1))
        if self.points <= order:
            raise ValidationError(
                describe(
                    "points",
                    f"more than the highest derivative order ({order})",
                    self.points,
                    hint="use at least 2*order + 8 points",
                )
            )
        roots = np.exp(2j * np.pi * np.arange(self.points) / self.points)
        vals = np.empty((times.size, self.points, *shape), complex)
        for i, t in enumerate(times):
            for j, w in enumerate(roots):
                vals[i, j] = _call(name, func, complex(t + h * w), shape)
        ks = np.arange(order + 1)
        kernel = roots[None, :] ** (-ks[:, None]) / self.points
        out = np.einsum("kj,nj...->kn...", kernel, vals).real
        scale = np.array([math.factorial(k) / h**k for k in ks])
        return out * scale.reshape((-1,) + (1,) * (out.ndim - 1))


def _call(name: str, func: MatrixFunction, t, shape: tuple[int, ...]) -> np.ndarray:
    try:
        val = func(t)
    except TypeError as exc:
        if isinstance(t, complex):
            raise ParameterTypeError(
                describe(
                    name,
                    "a callable that accepts complex t (for method='cauchy')",
                    func,
                    hint=f"{exc}; write it with NumPy functions or use method='central'",
                )
            ) from None
        raise
    arr = np.asarray(val, dtype=complex if isinstance(t, complex) else np.float64)
    if arr.size != math.prod(shape):
        raise ShapeError(
            describe(
                name, f"a value of shape {shape} at every t", f"shape {arr.shape} at t={float(t)!r}"
            )
        )
    return arr.reshape(shape)


def _as_sympy_matrix(name: str, value, t: sympy.Symbol, *, column: bool) -> sympy.Matrix:
    try:
        mat = sympy.Matrix(value) if not isinstance(value, sympy.MatrixBase) else value
    except (TypeError, ValueError, sympy.SympifyError):
        raise ParameterTypeError(
            describe(name, "a SymPy matrix (or nested list) of expressions in t", value)
        ) from None
    mat = sympy.Matrix(mat)
    if column and mat.shape[0] == 1 and mat.shape[1] > 1:
        mat = mat.T
    extra = mat.free_symbols - {t}
    if extra:
        raise ValidationError(
            describe(name, f"expressions in {t} only", f"free symbols {sorted(map(str, extra))}")
        )
    for entry in mat:
        for f in sympy.preorder_traversal(entry):
            if isinstance(f, NON_SMOOTH_FUNCTIONS):
                raise ValidationError(
                    describe(
                        name,
                        "smooth (infinitely differentiable) expressions",
                        str(f),
                        hint=f"{type(f).__name__} is not differentiable everywhere; the canonical "
                        "transformation needs up to 2n-1 derivatives",
                    )
                )
            if isinstance(f, sympy.core.function.AppliedUndef):
                raise ValidationError(
                    describe(
                        name,
                        "explicit expressions in t",
                        str(f),
                        hint="undefined functions cannot be evaluated",
                    )
                )
    return mat


@dataclass(frozen=True, eq=False)
class SymbolicDerivatives:
    """Exact derivatives of SymPy plant data, lambdified to NumPy on demand (cached).

    Parameters
    ----------
    A, B, d : sympy.Matrix
        ``(n, n)``, ``(n, m)`` and ``(n, 1)`` (``d`` may be ``None``) expressions in ``t``.
    t : sympy.Symbol
        The time symbol.
    """

    A: sympy.Matrix
    B: sympy.Matrix
    d: sympy.Matrix | None
    t: sympy.Symbol
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.t, sympy.Symbol):
            raise ParameterTypeError(describe("t", "a sympy.Symbol", self.t))
        A = _as_sympy_matrix("A", self.A, self.t, column=False)
        B = _as_sympy_matrix("B", self.B, self.t, column=True)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(describe("A", "a square matrix", f"shape {A.shape}"))
        if B.shape[0] != n:
            raise ShapeError(describe("B", f"{n} rows (as A)", f"shape {B.shape}"))
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        if self.d is not None:
            d = _as_sympy_matrix("d", self.d, self.t, column=True)
            if d.shape != (n, 1):
                raise ShapeError(describe("d", f"a vector of length {n}", f"shape {d.shape}"))
            object.__setattr__(self, "d", d)

    def _function(self, name: str, order: int):
        key = (name, order)
        if key not in self._cache:
            mat = getattr(self, name)
            entries = []
            cur = mat
            for k in range(order + 1):
                if k:
                    cur = cur.diff(self.t)
                entries.extend(list(cur))
            self._cache[key] = sympy.lambdify(self.t, entries, modules="numpy")
        return self._cache[key]

    def evaluate(self, name: str, times: np.ndarray, order: int) -> np.ndarray:
        """Derivatives ``0..order`` of ``name`` on ``times``: ``(order + 1, nt, rows, cols)``."""
        mat = getattr(self, name)
        rows, cols = mat.shape
        vals = self._function(name, order)(times)
        out = np.empty((order + 1, times.size, rows, cols))
        flat = out.reshape(order + 1, times.size, rows * cols)
        for idx, v in enumerate(vals):
            k, e = divmod(idx, rows * cols)
            flat[k, :, e] = np.broadcast_to(np.asarray(v, dtype=np.float64), times.shape)
        return out


@dataclass(frozen=True, eq=False)
class LTVPlant:
    r"""Linear time-varying plant ``x' = A(t) x + B(t) u + d(t)`` (dissertation, chapter 3).

    Build it with :meth:`from_sympy` (exact derivatives) or :meth:`from_callables`
    (numerical derivatives).  ``A``, ``B`` and ``d`` evaluate the data at a scalar time;
    :meth:`derivatives` returns derivatives on a grid.

    Parameters
    ----------
    A : callable
        ``t -> (n, n)`` array.
    B : callable
        ``t -> (n, m)`` array (``(n,)`` for one input).
    d : callable or None
        ``t -> (n,)`` array, the disturbance (``None``: no disturbance or unknown).
    differentiation : NumericalDifferentiation or SymbolicDerivatives
        How derivatives are obtained; required (there is no silent default).

    Notes
    -----
    Smoothness required by the construction (Valasek & Olgac 1995; dissertation
    section 3.2): ``B`` ``2 mu - 1`` times, ``A`` ``2 mu - 2`` times and, for the disturbance
    cancellation, ``d`` ``mu - 1`` times continuously differentiable, ``mu`` being the largest
    controllability index (``mu = n`` for one input).
    """

    A: MatrixFunction
    B: MatrixFunction
    d: MatrixFunction | None = None
    differentiation: NumericalDifferentiation | SymbolicDerivatives | None = None
    n_states: int = field(init=False)
    n_inputs: int = field(init=False)

    def __post_init__(self):
        for name in _NAMES:
            f = getattr(self, name)
            if f is not None and not callable(f):
                raise ParameterTypeError(describe(name, "a callable of time", f))
        if not callable(self.A) or not callable(self.B):
            raise ParameterTypeError(describe("A, B", "callables of time", (self.A, self.B)))
        if self.differentiation is None:
            raise ValidationError(
                describe(
                    "differentiation",
                    "a stated NumericalDifferentiation (method and step)",
                    None,
                    hint="e.g. NumericalDifferentiation('cauchy', step=0.5, points=32), or build "
                    "the plant with LTVPlant.from_sympy for exact derivatives",
                )
            )
        if not isinstance(self.differentiation, (NumericalDifferentiation, SymbolicDerivatives)):
            raise ParameterTypeError(
                describe(
                    "differentiation",
                    "a NumericalDifferentiation or SymbolicDerivatives",
                    self.differentiation,
                )
            )
        A0 = np.atleast_2d(np.asarray(self.A(0.0), dtype=np.float64))
        n = A0.shape[0]
        if A0.shape != (n, n):
            raise ShapeError(describe("A", "a square matrix A(t)", f"shape {A0.shape}"))
        B0 = np.asarray(self.B(0.0), dtype=np.float64)
        if B0.ndim == 1 or (n == 1 and B0.ndim == 0):
            B0 = B0.reshape(n, -1) if B0.size % max(n, 1) == 0 else B0
        if B0.ndim != 2 or B0.shape[0] != n or B0.shape[1] < 1:
            raise ShapeError(
                describe("B", f"an ({n}, m) matrix B(t) (as A)", f"shape {np.shape(B0)}")
            )
        if B0.shape[1] > n:
            raise ShapeError(describe("B", f"at most {n} columns", f"shape {B0.shape}"))
        if self.d is not None:
            d0 = np.asarray(self.d(0.0), dtype=np.float64)
            if d0.size != n:
                raise ShapeError(describe("d", f"a vector of length {n} d(t)", f"shape {d0.shape}"))
        object.__setattr__(self, "n_states", n)
        object.__setattr__(self, "n_inputs", int(B0.shape[1]))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_sympy(cls, A, B, d=None, *, t: sympy.Symbol) -> LTVPlant:
        """Plant from SymPy expressions in ``t``; derivatives are taken exactly.

        Parameters
        ----------
        A : (n, n) sympy.Matrix or nested list of expressions
        B : (n, m) sympy.Matrix, nested list, or a length-``n`` list for one input
        d : length-``n`` expressions, optional
        t : sympy.Symbol

        Raises
        ------
        ValidationError
            Free symbols other than ``t``, or non-smooth / undefined functions.
        """
        sym = SymbolicDerivatives(A, B, d, t)
        fA = sympy.lambdify(t, sym.A, modules="numpy")
        fB = sympy.lambdify(t, sym.B, modules="numpy")
        fd = None
        if sym.d is not None:
            fd_mat = sympy.lambdify(t, sym.d, modules="numpy")

            def fd(time, _f=fd_mat):
                return np.asarray(_f(time)).reshape(-1)

        # no dtype forced: the callables also accept complex t (method='cauchy')
        return cls(
            A=lambda time, _f=fA: np.asarray(_f(time)),
            B=lambda time, _f=fB: np.asarray(_f(time)),
            d=fd,
            differentiation=sym,
        )

    @classmethod
    def from_callables(
        cls,
        A: MatrixFunction,
        B: MatrixFunction,
        d: MatrixFunction | None = None,
        *,
        differentiation: NumericalDifferentiation,
    ) -> LTVPlant:
        """Plant from callables of a scalar time, with a stated numerical differentiation."""
        return cls(A=A, B=B, d=d, differentiation=differentiation)

    # ------------------------------------------------------------------ evaluation
    @property
    def symbolic(self) -> bool:
        """True when derivatives are exact (SymPy path)."""
        return isinstance(self.differentiation, SymbolicDerivatives)

    def _shape(self, name: str) -> tuple[int, int]:
        n, m = self.n_states, self.n_inputs
        return {"A": (n, n), "B": (n, m), "d": (n, 1)}[name]

    def derivatives(self, name: Literal["A", "B", "d"], times, order: int) -> np.ndarray:
        """Derivatives ``0..order`` of ``A``, ``B`` or ``d`` on a grid of times.

        Returns
        -------
        ndarray
            ``(order + 1, nt, rows, cols)``; ``d`` is returned as a column ``(n, 1)``.

        Raises
        ------
        ValidationError
            A derivative is not finite at some time (the time is reported), or ``d`` is
            requested from a plant without a disturbance.
        """
        if name not in _NAMES:
            raise ValidationError(describe("name", "'A', 'B' or 'd'", name))
        if name == "d" and self.d is None:
            raise ValidationError(describe("d", "a plant with a known disturbance d(t)", None))
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
            raise ValidationError(describe("order", "a non-negative integer", order))
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        shape = self._shape(name)
        with np.errstate(all="ignore"):  # non-finite values are reported below, with the time
            if self.symbolic:
                out = self.differentiation.evaluate(name, times, int(order))
            else:
                out = self.differentiation.derivatives(
                    name, getattr(self, name), shape, times, int(order)
                )
        if not np.all(np.isfinite(out)):
            k, i = np.argwhere(~np.isfinite(out).reshape(order + 1, times.size, -1).all(-1))[0]
            raise ValidationError(
                describe(
                    name,
                    f"data differentiable {order} times with finite derivatives",
                    f"a non-finite derivative of order {k} at t={float(times[i])!r}",
                )
            )
        return out

    def values(self, name: Literal["A", "B", "d"], times) -> np.ndarray:
        """Values of ``A``, ``B`` or ``d`` (column) on a grid: ``(nt, rows, cols)``."""
        return self.derivatives(name, times, 0)[0]

    def is_lti(self, times, *, rtol: float = 1e-12) -> bool:
        """True when ``A`` and ``B`` do not change over ``times`` (to ``rtol``)."""
        finite_float("rtol", rtol)
        out = True
        for name in ("A", "B"):
            v = self.values(name, times)
            scale = max(1.0, float(np.abs(v).max()))
            out &= bool(np.all(np.abs(v - v[0]) <= rtol * scale))
        return out
