r"""The time-varying state-feedback controller of chapter 3 on the compiled engine.

:class:`LTVController` runs one packed :class:`~l1coord.ltv.simulate.GainTable`,
``u = -K(t) x + F(t) r + u_d(t) - sum_a G_a(t) eta_a``, with the adaptive estimator of
mode ``"estimate"``; :func:`build_controller` builds the variants.  The law, the
variants and the estimator timing are described in :mod:`l1coord.ltv.engine`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit

from .._validate import positive, steps_per
from ..errors import ParameterTypeError, ValidationError, describe
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants
from .canonical import LTVDesign
from .estimator import DisturbanceEstimator, estimator_advance, estimator_sample
from .simulate import GainTable, frozen_time_table, table_control, table_row, tabulate
from .tracking import TrackingDesign

__all__ = [
    "LAYOUT",
    "LTVController",
    "VARIANTS",
    "build_controller",
    "closed_loop_coefficients",
    "foh_matrices",
    "ltv_init",
    "ltv_sample",
    "ltv_control",
    "ltv_advance",
]

VARIANTS = ("cancel", "no_cancellation", "estimate", "frozen", "track")

_table_row = table_row  # already a numba.njit function
_table_control = njit(table_control)
_est_sample = njit(estimator_sample)
_est_advance = njit(estimator_advance)

#: Parameters and state of :class:`LTVController`.  ``est = 1`` with an estimator; the
#: gain table comes last (its own layout:
#: :meth:`l1coord.ltv.simulate.GainTable.row_layout`), the estimator's parameters are
#: :meth:`l1coord.ltv.estimator.DisturbanceEstimator.pack`.  ``row_A`` and ``row_B``
#: are the offsets of ``A(t)`` and ``B(t)`` in one table row, ``est_A_s`` that of
#: ``A_s`` in the estimator's parameters (from those two layouts).
LAYOUT = Layout(
    name="LTV controller",
    sizes=("n", "m", "q", "N", "est", "nrow", "nest", "ntab", "row_A", "row_B", "est_A_s"),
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
def _complete(t, y, ptab, pe, g1, h, cs, row, where, offsets, n, m):
    """Finish the first-order-hold predictor step with ``g_(k+1)`` at the new state.

    ``where``: the offsets of ``xhat``, ``u_prev``, ``pending`` and the scratch in ``cs``;
    ``offsets``: those of ``A`` and ``B`` in a table row and of ``A_s`` in ``pe``.
    """
    xhat, u_prev, pend, scr = where
    oA, oB, oAs = offsets
    if cs[pend] == 0.0:
        return
    cs[pend] = 0.0
    _table_row(t, ptab, row)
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
    n, m, nrow, est, nest, row_A, row_B, est_A_s = layout_constants()
    o_h, o_gamma1, o_estimator, o_table = layout_constants()
    s_xhat, s_u_prev, s_pending, s_row, s_work = layout_constants()
    if est == 1:
        pe = pc[o_estimator : o_estimator + nest]
        row = cs[s_row : s_row + nrow]
        g1 = pc[o_gamma1 : o_gamma1 + n * n]
        where = (s_xhat, s_u_prev, s_pending, s_work)
        offsets = (row_A, row_B, est_A_s)
        _complete(t, y, pc[o_table:], pe, g1, pc[o_h], cs, row, where, offsets, n, m)
        _est_sample(y, pe, cs[s_xhat:])


def ltv_control(t, y, ref, pc, cs, u):
    """``u = -K x + F r + u_d - sum_a G_a eta_a`` from the table; records ``K(t)``."""
    n, m, N, nrow, est, nest, row_A, row_B, est_A_s = layout_constants()
    o_h, o_gamma1, o_estimator, o_table = layout_constants()
    s_xhat, s_d_filtered, s_gain, s_u_prev, s_pending, s_row, s_work = layout_constants()
    row = cs[s_row : s_row + nrow]
    if est == 1:
        pe = pc[o_estimator : o_estimator + nest]
        g1 = pc[o_gamma1 : o_gamma1 + n * n]
        where = (s_xhat, s_u_prev, s_pending, s_work)
        offsets = (row_A, row_B, est_A_s)
        _complete(t, y, pc[o_table:], pe, g1, pc[o_h], cs, row, where, offsets, n, m)
    dest = cs[s_d_filtered : s_d_filtered + n * N].reshape((n, N)).T
    _table_control(t, y, ref, dest, pc[o_table:], row, u)
    for k in range(m * n):
        cs[s_gain + k] = row[k]


def ltv_advance(t, y, ref, u, pc, cs):
    """Advance filter (exact ZOH) and predictor (first-order hold, completed next step)."""
    n, m, N, nrow, est, nest, row_A, row_B, est_A_s = layout_constants()
    o_h, o_gamma1, o_estimator = layout_constants()
    s_xhat, s_u_prev, s_pending, s_row, s_work = layout_constants()
    if est == 0:
        return
    pe = pc[o_estimator : o_estimator + nest]
    og = o_gamma1
    h = pc[o_h]
    row = cs[s_row : s_row + nrow]  # the table row at t, left by ltv_control at this step
    model = cs[s_work : s_work + n]
    gk = cs[s_work + n : s_work + 2 * n]
    for i in range(n):
        f = 0.0
        g = 0.0
        for j in range(n):
            f += row[row_A + i * n + j] * y[j]
            g -= pe[est_A_s + i * n + j] * y[j]
        for j in range(m):
            f += row[row_B + i * m + j] * u[j]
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
class LTVController(LayoutController):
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
        h_est = self.T_s if h is None else h
        nest = 0 if est is None else est.pack(h_est).size
        rows = self.table.row_layout()
        est_A_s = 0 if est is None else est.param_layout(h_est)["A_s"][0].start
        return LAYOUT.bind(
            dict(
                n=n,
                m=m,
                q=q,
                N=self.filter_order,
                est=int(est is not None),
                nrow=self.table.row_length(),
                nest=nest,
                ntab=self.table.pack().size,
                row_A=rows["A"][0],
                row_B=rows["B"][0],
                est_A_s=est_A_s,
            )
        )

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
        return self.layout(h).pack(dict(h=h, gamma1=gamma1, estimator=est, table=self.table.pack()))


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
