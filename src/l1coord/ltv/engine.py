r"""Chapter 3 on the compiled engine: an LTV plant and the time-varying state-feedback controller.

:class:`LTVEnginePlant` presents an :class:`~l1coord.ltv.plant.LTVPlant`
``x' = A(t) x + B(t) u + s d(t)`` to :func:`l1coord.sim.simulate`, every state measured
(``output_index = (0, .., n-1)``); the switch ``s`` in {0, 1} (``disturbance=``) is a
parameter, so runs "with" and "without the disturbance term" are one compiled loop.

* **SymPy path** (``from_sympy`` plants): the kernel source is generated from the expressions,
  element by element into ``dx`` (:func:`sympy.printing.pycode`, ``math`` module, common
  subexpressions shared).  Every number in the expressions except exponents is *lifted* into
  the parameter vector, so examples that differ only in their coefficients (another rate
  ``omega``, amplitude or disturbance scale) share one compiled loop; a coefficient that
  becomes exactly 0 or 1 changes the expression's structure and compiles another loop.
* **Callables path**: ``A``, ``B``, ``d`` and their first derivatives are tabulated on a
  uniform grid of step ``dt`` and the kernel evaluates the cubic Hermite interpolant, whose
  error is at most ``dt^4/384 max|f''''|`` per entry (plus the error of the stated numerical
  first derivative, :class:`~l1coord.ltv.plant.NumericalDifferentiation`).  Outside the grid
  the interpolant is clamped to the end values, so the grid must cover the run.

:class:`LTVController` implements the engine's controller protocol for one packed
:class:`~l1coord.ltv.simulate.GainTable`:

    ``u = -K(t) x + F(t) r + u_d(t) - sum_a G_a(t) eta_a``,

with ``K, F, u_d, G`` interpolated linearly from the table
(:func:`~l1coord.ltv.simulate.table_control`) and
``eta_a`` the filtered derivatives of the adaptive estimate (mode ``"estimate"``).  The
variants (:func:`build_controller`): ``"cancel"`` (known ``d``), ``"no_cancellation"``,
``"estimate"``, ``"frozen"`` (frozen-time pole placement) and ``"track"`` (reference gain
``F``, with cancellation).

Estimator timing.  The piecewise-constant law runs in ``ctrl_sample`` at ``t = i T_s``:
``d_hat = -Phi_s(T_s)^-1 e^(A_s T_s) (xhat - x)``.  The derivative filter is stepped exactly
(zero-order hold of the held ``d_hat``).  The predictor
``xhat' = A_s xhat + g(t) + d_hat`` with ``g = A(t) x + B(t) u - A_s x`` is stepped with a
first-order hold of ``g`` over each step ``[t_k, t_k + h]``:

    ``xhat_(k+1) = e^(A_s h) xhat_k + Phi_s(h) (g_k + d_hat) + Gamma_1(h) (g_(k+1) - g_k)/h``,
    ``Gamma_1(h) = integral_0^h e^(A_s (h - s)) s ds``,

exact for ``g`` linear in time on the step (local error ``O(h^3 max|g''|)``).  ``g_(k+1)`` needs
the state at the end of the step, so ``ctrl_advance`` adds every term except the last and the
next ``ctrl_sample`` / ``ctrl_control`` (which see ``x_(k+1)``) complete it.  ``A`` and ``B``
of ``g`` come from the table (linear interpolation; exact at table nodes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import sympy
from numba import njit
from sympy.printing.pycode import pycode

from .._validate import as_vector, positive, steps_per
from ..errors import ParameterTypeError, ValidationError, describe
from ..models.base import AbstractPlant
from ..sim.codegen import Kernel
from ..sim.layout import BoundLayout, Layout, layout_constants
from .canonical import LTVDesign
from .estimator import DisturbanceEstimator, estimator_advance, estimator_sample
from .plant import LTVPlant, SymbolicDerivatives
from .simulate import GainTable, frozen_time_table, table_control, table_row, tabulate
from .tracking import TrackingDesign

__all__ = [
    "LTVEnginePlant",
    "ltv_hermite_derivative",
    "LTVController",
    "build_controller",
    "VARIANTS",
    "foh_matrices",
    "ltv_init",
    "ltv_sample",
    "ltv_control",
    "ltv_advance",
    "closed_loop_coefficients",
]

VARIANTS = ("cancel", "no_cancellation", "estimate", "frozen", "track")


# ---------------------------------------------------------------------------------- plant
def _lift(expr: sympy.Expr, values: list[float]) -> sympy.Expr:
    """Replace every number of ``expr`` (except exponents) by a symbol ``c<k>``."""
    if expr.is_Number:
        sym = sympy.Symbol(f"c{len(values)}")
        values.append(float(expr))
        return sym
    if expr.is_Pow:
        return sympy.Pow(_lift(expr.base, values), expr.exp, evaluate=False)
    if not expr.args:
        return expr
    args = [_lift(a, values) for a in expr.args]
    try:
        return expr.func(*args, evaluate=False)
    except TypeError:
        return expr.func(*args)


def _sympy_source(sym: SymbolicDerivatives) -> tuple[str, np.ndarray]:
    """Kernel source ``f(t, x, u, p, dx)`` and its lifted constants (``p[1:]``)."""
    t = sympy.Symbol("t")
    A = sym.A.xreplace({sym.t: t})
    B = sym.B.xreplace({sym.t: t})
    d = None if sym.d is None else sym.d.xreplace({sym.t: t})
    n, m = B.shape
    values: list[float] = []
    entries, where = [], []
    for i in range(n):
        for j in range(n):
            if A[i, j] != 0:
                entries.append(_lift(A[i, j], values))
                where.append((i, f"x[{j}]"))
        for j in range(m):
            if B[i, j] != 0:
                entries.append(_lift(B[i, j], values))
                where.append((i, f"u[{j}]"))
        if d is not None and d[i] != 0:
            entries.append(_lift(d[i], values))
            where.append((i, "s"))
    subs, reduced = sympy.cse(entries, symbols=sympy.numbered_symbols("w"), optimizations=None)
    lines = ["def ltv_sympy_derivative(t, x, u, p, dx):", "    s = p[0]"]
    lines += [f"    c{k} = p[{k + 1}]" for k in range(len(values))]
    lines += [f"    {name} = {pycode(val)}" for name, val in subs]
    terms: list[list[str]] = [[] for _ in range(n)]
    for (i, factor), e in zip(where, reduced):
        terms[i].append(f"({pycode(e)}) * {factor}")
    for i in range(n):
        lines.append(f"    dx[{i}] = " + (" + ".join(terms[i]) if terms[i] else "0.0"))
    return "\n".join(lines) + "\n", np.asarray(values, dtype=np.float64)


def ltv_hermite_derivative(t, x, u, p, dx):
    """Kernel ``x' = A(t) x + B(t) u + s d(t)`` from a cubic-Hermite table (callables path).

    ``p = [s, n, m, nt, t0, dt, rows]``; a row holds ``A, B, d`` then ``A', B', d'`` (row-major),
    ``2 (n n + n m + n)`` numbers.  Clamped outside ``[t0, t0 + (nt - 1) dt]``.
    """
    s = p[0]
    n = int(p[1])
    m = int(p[2])
    nt = int(p[3])
    t0 = p[4]
    dt = p[5]
    half = n * n + n * m + n
    length = 2 * half
    r = (t - t0) / dt
    if r <= 0.0:
        i = 0
        f = 0.0
    elif r >= nt - 1:
        i = nt - 2
        f = 1.0
    else:
        i = int(r)
        f = r - i
    h00 = (1.0 + 2.0 * f) * (1.0 - f) * (1.0 - f)
    h10 = f * (1.0 - f) * (1.0 - f) * dt
    h01 = f * f * (3.0 - 2.0 * f)
    h11 = f * f * (f - 1.0) * dt
    a = 6 + i * length
    b = a + length
    for k in range(n):
        acc = 0.0
        for e in range(n + m + 1):
            if e < n:
                idx = k * n + e
                factor = x[e]
            elif e < n + m:
                idx = n * n + k * m + (e - n)
                factor = u[e - n]
            else:
                idx = n * n + n * m + k
                factor = s
            val = (
                h00 * p[a + idx]
                + h10 * p[a + half + idx]
                + h01 * p[b + idx]
                + h11 * p[b + half + idx]
            )
            acc += val * factor
        dx[k] = acc


@dataclass(frozen=True, eq=False)
class LTVEnginePlant(AbstractPlant):
    r"""The plant ``x' = A(t) x + B(t) u + s d(t)`` for :func:`l1coord.sim.simulate`.

    Parameters
    ----------
    plant : LTVPlant
        SymPy plants get a generated kernel (exact data); callables plants a cubic-Hermite
        table on ``grid`` (see the module docstring for the error).
    x0 : (n,) array_like
        Initial state.
    disturbance : bool
        ``s = 1`` applies ``d(t)``, ``s = 0`` removes it (same compiled loop).  Ignored for a
        plant without ``d``.
    grid : (t0, t1, dt), optional
        Tabulation grid of the callables path (required there, ignored on the SymPy path); it
        must cover the run.
    name : str

    Attributes
    ----------
    n_states, n_inputs, n_outputs : int
    output_index : tuple of int
        All states are measured.
    params : ndarray
        ``[s, lifted constants]`` (SymPy) or ``[s, n, m, nt, t0, dt, rows]`` (callables).
    """

    plant: LTVPlant
    x0: np.ndarray
    disturbance: bool = True
    grid: tuple | None = None
    name: str = "LTV plant"
    source: str | None = field(init=False, default=None)
    params: np.ndarray = field(init=False)

    def __post_init__(self):
        if not isinstance(self.plant, LTVPlant):
            raise ParameterTypeError(describe("plant", "an LTVPlant", self.plant))
        if not isinstance(self.disturbance, (bool, np.bool_)):
            raise ParameterTypeError(describe("disturbance", "a bool", self.disturbance))
        n = self.plant.n_states
        object.__setattr__(self, "x0", as_vector("x0", self.x0, n))
        s = 1.0 if (self.disturbance and self.plant.d is not None) else 0.0
        if self.plant.symbolic:
            src, consts = _sympy_source(self.plant.differentiation)
            object.__setattr__(self, "source", src)
            object.__setattr__(self, "params", np.concatenate([[s], consts]))
            return
        if not isinstance(self.grid, (tuple, list)) or len(self.grid) != 3:
            raise ParameterTypeError(
                describe(
                    "grid",
                    "a tabulation grid (t0, t1, dt) for a plant given by callables",
                    self.grid,
                )
            )
        t0, t1 = float(self.grid[0]), float(self.grid[1])
        dt = positive("grid[2]", self.grid[2])
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ValidationError(describe("grid", "finite t0 < t1", self.grid))
        nt = int(np.ceil((t1 - t0) / dt - 1e-9)) + 1
        times = t0 + dt * np.arange(nt)
        parts = []
        for name in ("A", "B", "d"):
            if name == "d" and self.plant.d is None:
                parts.append(np.zeros((2, nt, n)))
                continue
            D = self.plant.derivatives(name, times, 1)
            parts.append(D.reshape(2, nt, -1))
        rows = np.concatenate(
            [
                np.concatenate([p[0] for p in parts], axis=1),
                np.concatenate([p[1] for p in parts], axis=1),
            ],
            axis=1,
        )
        head = [s, n, self.plant.n_inputs, nt, t0, dt]
        object.__setattr__(self, "params", np.concatenate([head, rows.ravel()]))

    @property
    def n_states(self) -> int:
        return self.plant.n_states

    @property
    def n_inputs(self) -> int:
        return self.plant.n_inputs

    @property
    def n_outputs(self) -> int:
        return self.plant.n_states

    @property
    def output_index(self) -> tuple[int, ...]:
        return tuple(range(self.plant.n_states))

    def derivative(self, t: float, x, u) -> np.ndarray:
        """Evaluate the kernel in plain Python (the generated source on the SymPy path)."""
        if self.source is None:
            return AbstractPlant.derivative(self, t, x, u)
        namespace = {"math": math}
        exec(compile(self.source, "<ltv_sympy_derivative>", "exec"), namespace)
        dx = np.zeros(self.n_states)
        namespace["ltv_sympy_derivative"](
            float(t), np.asarray(x, dtype=float), np.asarray(u, dtype=float), self.params, dx
        )
        return dx

    def derivative_kernel(self) -> Kernel:
        if self.source is not None:
            return Kernel(source=self.source, role="LTV plant derivative")
        return Kernel(ltv_hermite_derivative, role="LTV plant derivative")


# ---------------------------------------------------------------------------------- controller
_table_row = table_row  # already a numba.njit function
_table_control = njit(table_control)
_est_sample = njit(estimator_sample)
_est_advance = njit(estimator_advance)

#: Parameters and state of :class:`LTVController`.  ``est = 1`` with an estimator; the
#: gain table comes last (its own layout: :meth:`GainTable.row_layout`), the estimator's
#: parameters are :meth:`DisturbanceEstimator.pack`.
LAYOUT = Layout(
    name="LTV controller",
    sizes=("n", "m", "q", "N", "est", "nrow", "nest", "ntab"),
    params=(
        ("h", ()),
        ("gamma1", "est * n * n"),  # Gamma_1(h) of the first-order hold
        ("estimator", "nest"),
        ("table", "ntab"),
    ),
    state=(
        ("xhat", "n", "state"),
        ("d_hat", "n", "state"),
        ("d_filtered", "n * N", "filter_state"),
        ("gain", "m * n", "gain_entry"),
        ("u_prev", "m"),
        ("pending", 1),
        ("row", "nrow"),
        ("work", "4 * n + N"),  # model (n), g_k (n), estimator scratch (2 n + N)
    ),
)


@njit
def _complete(t, y, ptab, pe, g1, h, cs, xhat, u_prev, pend, row, scr, n, m, q):
    """Finish the first-order-hold predictor step with ``g_(k+1)`` at the new state."""
    if cs[pend] == 0.0:
        return
    cs[pend] = 0.0
    _table_row(t, ptab, row)
    oA = m * n + m * m + m + q * m * n
    oB = oA + n * n
    oAs = 5 + 3 * n * n
    for i in range(n):
        g = 0.0
        for j in range(n):
            g += (row[oA + i * n + j] - pe[oAs + i * n + j]) * y[j]
        for j in range(m):
            g += row[oB + i * m + j] * cs[u_prev + j]
        cs[scr + i] = g
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += g1[i * n + j] * cs[scr + j]
        cs[xhat + i] += acc / h


def ltv_init(t, y, ref, pc, cs):
    """Controller state at rest; predictor ``xhat(0) = x(0)``, ``d_hat = 0``."""
    n, s_xhat = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(n):
        cs[s_xhat + i] = y[i]


def ltv_sample(t, y, ref, pc, cs):
    """At ``t = i T_s``: complete the predictor step, then the piecewise-constant law."""
    n, m, q, nrow, est, nest, o_h, o_gamma1, o_estimator, o_table = layout_constants()
    s_xhat, s_u_prev, s_pending, s_row, s_work = layout_constants()
    if est == 1:
        pe = pc[o_estimator : o_estimator + nest]
        row = cs[s_row : s_row + nrow]
        g1 = pc[o_gamma1 : o_gamma1 + n * n]
        _complete(
            t,
            y,
            pc[o_table:],
            pe,
            g1,
            pc[o_h],
            cs,
            s_xhat,
            s_u_prev,
            s_pending,
            row,
            s_work,
            n,
            m,
            q,
        )
        _est_sample(y, pe, cs[s_xhat:])


def ltv_control(t, y, ref, pc, cs, u):
    """``u = -K x + F r + u_d - sum_a G_a eta_a`` from the table; records ``K(t)``."""
    n, m, q, N, nrow, est, nest, o_h, o_gamma1, o_estimator, o_table = layout_constants()
    s_xhat, s_d_filtered, s_gain, s_u_prev, s_pending, s_row, s_work = layout_constants()
    row = cs[s_row : s_row + nrow]
    if est == 1:
        pe = pc[o_estimator : o_estimator + nest]
        g1 = pc[o_gamma1 : o_gamma1 + n * n]
        _complete(
            t,
            y,
            pc[o_table:],
            pe,
            g1,
            pc[o_h],
            cs,
            s_xhat,
            s_u_prev,
            s_pending,
            row,
            s_work,
            n,
            m,
            q,
        )
    dest = cs[s_d_filtered : s_d_filtered + n * N].reshape((n, N)).T
    _table_control(t, y, ref, dest, pc[o_table:], row, u)
    for k in range(m * n):
        cs[s_gain + k] = row[k]


def ltv_advance(t, y, ref, u, pc, cs):
    """Advance filter (exact ZOH) and predictor (first-order hold, completed next step)."""
    n, m, q, N, nrow, est, nest, o_h, o_gamma1, o_estimator = layout_constants()
    s_xhat, s_u_prev, s_pending, s_row, s_work = layout_constants()
    if est == 0:
        return
    pe = pc[o_estimator : o_estimator + nest]
    og = o_gamma1
    h = pc[o_h]
    row = cs[s_row : s_row + nrow]  # the table row at t, left by ltv_control at this step
    oA = m * n + m * m + m + q * m * n
    oB = oA + n * n
    oAs = 5 + 3 * n * n
    model = cs[s_work : s_work + n]
    gk = cs[s_work + n : s_work + 2 * n]
    for i in range(n):
        f = 0.0
        g = 0.0
        for j in range(n):
            f += row[oA + i * n + j] * y[j]
            g -= pe[oAs + i * n + j] * y[j]
        for j in range(m):
            f += row[oB + i * m + j] * u[j]
        model[i] = f
        gk[i] = f + g
    _est_advance(y, model, pe, cs[s_xhat:], cs[s_work + 2 * n : s_work + 4 * n + N])
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += pc[og + i * n + j] * gk[j]
        cs[s_xhat + i] -= acc / h
    for j in range(m):
        cs[s_u_prev + j] = u[j]
    cs[s_pending] = 1.0


def foh_matrices(A_s: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``(e^(A_s h), Phi_s(h), Gamma_1(h))`` from one matrix exponential.

    ``exp([[A_s, I, 0], [0, 0, I], [0, 0, 0]] h)`` has the blocks ``e^(A_s h)``,
    ``Phi_s(h) = integral_0^h e^(A_s (h-s)) ds`` and
    ``Gamma_1(h) = integral_0^h e^(A_s (h-s)) s ds`` in its first block row.
    """
    n = A_s.shape[0]
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A_s
    M[:n, n : 2 * n] = np.eye(n)
    M[n : 2 * n, 2 * n :] = np.eye(n)
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n : 2 * n], E[:n, 2 * n :]


@dataclass(frozen=True, eq=False)
class LTVController:
    r"""Time-varying state feedback with disturbance cancellation, for the compiled engine.

    Parameters
    ----------
    table : GainTable
        Gains on a uniform grid covering the run (the kernels clamp outside it).
    T_s : float, optional
        Sample period; the estimator's ``T_s`` with an estimator (given values must agree),
        otherwise required (without an estimator nothing happens at samples, so any multiple
        of the step ``h`` will do, e.g. ``h`` itself).
    estimator : DisturbanceEstimator, optional
        Required exactly when the table's mode is ``"estimate"``; its filter order must be
        at least the table's ``q``.
    variant : str
        Label stored in results (one of :data:`VARIANTS`).

    Notes
    -----
    Law and estimator scheme: module docstring.  ``state_layout()`` exposes ``xhat``,
    ``d_hat`` (the held estimate), ``d_filtered`` (``eta``, ``(n, N)`` flattened row-major,
    ``eta[i, a] = d_f_i^(a)``) and ``gain`` (``K(t)`` flattened, ``(m, n)`` row-major).
    """

    table: GainTable
    T_s: float | None = None
    estimator: DisturbanceEstimator | None = None
    variant: str = "cancel"

    def __post_init__(self):
        if not isinstance(self.table, GainTable):
            raise ParameterTypeError(describe("table", "a GainTable", self.table))
        if self.variant not in VARIANTS:
            raise ValidationError(describe("variant", f"one of {VARIANTS}", self.variant))
        nt, n, m, q = self.table.shape
        est = self.estimator
        if (self.table.mode == "estimate") != (est is not None):
            raise ValidationError(
                describe("estimator", "an estimator exactly when the table mode is 'estimate'", est)
            )
        if est is not None:
            if not isinstance(est, DisturbanceEstimator) or est.n_states != n:
                raise ParameterTypeError(
                    describe("estimator", f"a DisturbanceEstimator for n={n}", est)
                )
            if est.filter_order < q:
                raise ValidationError(
                    describe("estimator.filter_order", f"at least {q}", est.filter_order)
                )
            if self.T_s is not None and abs(positive("T_s", self.T_s) - est.T_s) > 1e-12:
                raise ValidationError(describe("T_s", f"the estimator's T_s = {est.T_s}", self.T_s))
            object.__setattr__(self, "T_s", est.T_s)
        elif self.T_s is None:
            raise ValidationError(
                describe(
                    "T_s",
                    "a sample period (no estimator given)",
                    None,
                    hint="e.g. the integration step h",
                )
            )
        else:
            object.__setattr__(self, "T_s", positive("T_s", self.T_s))

    @property
    def n_states(self) -> int:
        return self.table.shape[1]

    @property
    def n_inputs(self) -> int:
        return self.table.shape[2]

    @property
    def n_outputs(self) -> int:
        return self.n_states

    @property
    def n_ref(self) -> int:
        return self.n_inputs

    @property
    def filter_order(self) -> int:
        return self.estimator.filter_order if self.estimator is not None else 1

    def layout(self, h: float | None = None) -> BoundLayout:
        """The parameter and state layout (:data:`LAYOUT`, bound to this controller's sizes).

        The size of the estimator's parameters does not depend on ``h``; ``h`` defaults to
        ``T_s``.
        """
        nt, n, m, q = self.table.shape
        est = self.estimator
        nest = 0 if est is None else est.pack(self.T_s if h is None else h).size
        return LAYOUT.bind(
            n=n,
            m=m,
            q=q,
            N=self.filter_order,
            est=int(est is not None),
            nrow=self.table.row_length(),
            nest=nest,
            ntab=self.table.pack().size,
        )

    @property
    def n_state(self) -> int:
        return self.layout().n_state

    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        """Recorded controller signals: name -> (start, stop, dimension)."""
        return self.layout().state_layout()

    def kernels(self) -> dict[str, Kernel]:
        """The four kernels, specialised to the sizes (the table's length is not baked)."""
        return self.layout().kernels(ltv_init, ltv_sample, ltv_control, ltv_advance)

    def pack(self, h: float) -> np.ndarray:
        """Parameters for the integration step ``h`` (:data:`LAYOUT`).

        Raises
        ------
        ValidationError
            ``T_s`` is not an integer multiple of ``h``.
        """
        h = positive("h", h)
        steps_per("T_s", self.T_s, h)
        if self.estimator is not None:
            est = self.estimator.pack(h)
            gamma1 = foh_matrices(self.estimator.A_s, h)[2].ravel()
        else:
            est = np.zeros(0)
            gamma1 = np.zeros(0)
        return self.layout(h).pack(h=h, gamma1=gamma1, estimator=est, table=self.table.pack())


def build_controller(
    design: LTVDesign,
    variant: str,
    times,
    *,
    T_s: float | None = None,
    tracking: TrackingDesign | None = None,
    estimator: DisturbanceEstimator | None = None,
) -> LTVController:
    """The controller of one variant, tabulated on ``times``.

    Parameters
    ----------
    design : LTVDesign
    variant : {"cancel", "no_cancellation", "estimate", "frozen", "track"}
        ``"cancel"``: known-``d`` cancellation (section 3.2.1); ``"no_cancellation"``: ``-K x``
        only; ``"estimate"``: cancellation of the adaptive estimate (``estimator`` required);
        ``"frozen"``: frozen-time pole placement ``-K_frozen(t) x`` (baseline); ``"track"``:
        ``tracking`` feed-forward with cancellation of the known ``d`` (or ``"ignore"`` when
        the tracking design does not cancel, or the plant has no ``d``).
    times : (nt,) uniform grid covering the run
    T_s : float, optional
        Sample period when there is no estimator.
    tracking : TrackingDesign, optional
        Required for ``"track"``.
    estimator : DisturbanceEstimator, optional
        Required for ``"estimate"``.
    """
    if not isinstance(design, LTVDesign):
        raise ParameterTypeError(describe("design", "an LTVDesign", design))
    if variant not in VARIANTS:
        raise ValidationError(describe("variant", f"one of {VARIANTS}", variant))
    if variant == "estimate" and estimator is None:
        raise ValidationError(describe("estimator", "a DisturbanceEstimator for 'estimate'", None))
    if variant == "track" and tracking is None:
        raise ValidationError(describe("tracking", "a TrackingDesign for 'track'", None))
    has_d = design.plant.d is not None
    if variant == "frozen":
        table = frozen_time_table(design.plant, design.polynomials, times)
    elif variant == "estimate":
        table = tabulate(design, times, disturbance="estimate")
    elif variant == "track":
        mode = "cancel" if has_d and tracking.cancel_disturbance else "ignore"
        table = tabulate(design, times, disturbance=mode, tracking=tracking)
    elif variant == "cancel" and has_d:
        table = tabulate(design, times, disturbance="cancel")
    else:
        table = tabulate(design, times, disturbance="ignore")
    return LTVController(
        table=table,
        T_s=T_s,
        estimator=estimator if variant == "estimate" else None,
        variant=variant,
    )


def closed_loop_coefficients(design: LTVDesign, times, gains) -> np.ndarray:
    r"""Last-row coefficients of ``(T A_cl + T') T^-1``, ``A_cl = A - B K``, along a run.

    For the LTV gain this matrix is the constant companion matrix of the desired polynomial,
    whose last row is ``-[p_0 .. p_(n-1)]``; for any other gain (e.g. frozen-time) it varies.

    Parameters
    ----------
    design : LTVDesign
        Supplies ``T``, ``T'`` and the plant data.
    times : (k,)
    gains : (k, m, n) or (k, m n)
        The gain ``K(t)`` applied in the run (e.g. the recorded ``gain`` signal).

    Returns
    -------
    ndarray
        ``(k, n)``: ``-(row sigma_m of the transformed matrix)``, i.e. the coefficients
        ``[p_0(t) .. p_(n-1)(t)]`` to compare with ``DesiredPolynomial.p`` (one input).
    """
    data = design.evaluate(times)
    k, n, m = data.times.size, design.n_states, design.n_inputs
    K = np.asarray(gains, dtype=np.float64).reshape(k, m, n)
    Acl = data.A - data.B @ K
    M = (data.T @ Acl + data.T_dot) @ data.T_inv
    return -M[:, -1, :]
