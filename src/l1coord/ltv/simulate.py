r"""Tabulated gains for compiled simulation and a plain NumPy/SciPy reference simulation.

The gains of chapter 3 are time-varying and computed in NumPy (:mod:`.canonical`), so a
compiled loop does not recompute them: :func:`tabulate` samples everything the closed loop
needs on a uniform time grid, :meth:`GainTable.pack` flattens it into one float64 array and
the kernels :func:`table_row` / :func:`table_control` interpolate it linearly (interpolation
error about ``dt^2/8 max|K''|``).  The control law read from a table is

    ``u = -K(t) x + F(t) r(t) + u_d(t) - sum_a G_a(t) dest^(a)``,

with ``u_d`` the cancellation feed-forward of a known disturbance (mode ``"cancel"``) and
``dest^(a)`` the filtered derivatives of an estimated one (mode ``"estimate"``).

:func:`simulate_reference` integrates the closed loop with :func:`scipy.integrate.solve_ivp`
(the true plant from the plant's own callables, the gains from cubic splines of a table);
with an estimator it restarts the integration at every sample ``t = i T_s``.  It is the
engine-agnostic oracle for tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.interpolate
from numba import njit

from .._validate import as_array, as_vector, positive
from ..errors import ParameterTypeError, ShapeError, SimulationError, ValidationError, describe
from .canonical import LTVDesign, frozen_time_gain
from .estimator import DisturbanceEstimator
from .plant import LTVPlant
from .tracking import TrackingDesign, reference_values

__all__ = [
    "GainTable",
    "tabulate",
    "frozen_time_table",
    "table_row",
    "table_control",
    "ReferenceResult",
    "simulate_reference",
]

_MODES = ("cancel", "ignore", "estimate")
_HEADER = 7  # nt, n, m, q, t0, dt, mode


@dataclass(frozen=True, eq=False)
class GainTable:
    r"""Closed-loop gains on a uniform grid (see the module docstring for the law).

    Attributes
    ----------
    times : (nt,)
    K : (nt, m, n)
    F : (nt, m, m)
        Reference gain (zero without tracking).
    u_d : (nt, m)
        Known-disturbance feed-forward (zero unless ``mode == "cancel"``).
    G : (q, nt, m, n)
        Gains on disturbance derivatives (used in ``"estimate"`` mode).
    A, B : (nt, n, n), (nt, n, m)
        Plant data (for a predictor).
    mode : {"cancel", "ignore", "estimate"}
    """

    times: np.ndarray
    K: np.ndarray
    F: np.ndarray
    u_d: np.ndarray
    G: np.ndarray
    A: np.ndarray
    B: np.ndarray
    mode: str

    def __post_init__(self):
        times = as_vector("times", self.times)
        if times.size < 2:
            raise ValidationError(describe("times", "at least 2 grid times", times.size))
        dt = np.diff(times)
        if np.any(dt <= 0) or np.ptp(dt) > 1e-9 * dt.mean() * max(1.0, times.size):
            raise ValidationError(
                describe("times", "a uniform increasing grid", "non-uniform spacing")
            )
        if self.mode not in _MODES:
            raise ValidationError(describe("mode", f"one of {_MODES}", self.mode))
        nt = times.size
        K = as_array("K", self.K, ndim=3)
        m, n = K.shape[1:]
        checks = {
            "K": (nt, m, n),
            "F": (nt, m, m),
            "u_d": (nt, m),
            "A": (nt, n, n),
            "B": (nt, n, m),
        }
        object.__setattr__(self, "times", times)
        for name, shape in checks.items():
            object.__setattr__(self, name, as_array(name, getattr(self, name), shape=shape))
        G = as_array("G", self.G, ndim=4)
        if G.shape[1:] != (nt, m, n):
            raise ShapeError(describe("G", f"shape (q, {nt}, {m}, {n})", f"shape {G.shape}"))
        object.__setattr__(self, "G", G)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """``(nt, n, m, q)``."""
        return self.times.size, self.K.shape[2], self.K.shape[1], self.G.shape[0]

    def row_layout(self) -> dict[str, tuple[int, tuple[int, ...]]]:
        """Offsets of the quantities in one packed row: name -> (offset, shape)."""
        _, n, m, q = self.shape
        out, o = {}, 0
        for name, shape in (
            ("K", (m, n)),
            ("F", (m, m)),
            ("u_d", (m,)),
            ("G", (q, m, n)),
            ("A", (n, n)),
            ("B", (n, m)),
        ):
            out[name] = (o, shape)
            o += int(np.prod(shape))
        return out

    def row_length(self) -> int:
        _, n, m, q = self.shape
        return m * n + m * m + m + q * m * n + n * n + n * m

    def pack(self) -> np.ndarray:
        """Flat float64 array: header ``[nt, n, m, q, t0, dt, mode]`` then ``nt`` rows."""
        nt, n, m, q = self.shape
        rows = np.concatenate(
            [
                self.K.reshape(nt, -1),
                self.F.reshape(nt, -1),
                self.u_d,
                np.moveaxis(self.G, 0, 1).reshape(nt, -1),
                self.A.reshape(nt, -1),
                self.B.reshape(nt, -1),
            ],
            axis=1,
        )
        dt = (self.times[-1] - self.times[0]) / (nt - 1)
        head = np.array([nt, n, m, q, self.times[0], dt, _MODES.index(self.mode)], float)
        return np.concatenate([head, rows.ravel()])


def tabulate(
    design: LTVDesign, times, *, disturbance: str = "cancel", tracking: TrackingDesign | None = None
) -> GainTable:
    """Tabulate the closed loop of ``design`` on a uniform grid.

    Parameters
    ----------
    design : LTVDesign
    times : (nt,) uniform grid
    disturbance : {"cancel", "ignore", "estimate"}
        ``"cancel"``: feed-forward from the plant's known ``d`` (section 3.2.1); ``"ignore"``: no
        disturbance term; ``"estimate"``: gains ``G`` for estimated derivatives (section 3.3).
    tracking : TrackingDesign, optional
        Adds the reference gain ``F`` and its disturbance offset (section 3.2.2, our choice); its
        ``design`` must be ``design``.
    """
    if not isinstance(design, LTVDesign):
        raise ParameterTypeError(describe("design", "an LTVDesign", design))
    if disturbance not in _MODES:
        raise ValidationError(describe("disturbance", f"one of {_MODES}", disturbance))
    if disturbance == "cancel" and design.plant.d is None:
        raise ValidationError(
            describe(
                "disturbance", "'ignore' or 'estimate' for a plant without a known d", disturbance
            )
        )
    times = as_vector("times", times)
    data = design.evaluate(times)
    nt, m = times.size, design.n_inputs
    F = np.zeros((nt, m, m))
    G = data.G
    if tracking is not None:
        if not isinstance(tracking, TrackingDesign) or tracking.design is not design:
            raise ParameterTypeError(
                describe("tracking", "a TrackingDesign of this design", tracking)
            )
        _, F, G = tracking.gains(times)
    if disturbance == "ignore" or (tracking is not None and not tracking.cancel_disturbance):
        G = np.zeros_like(G)
    u_d = np.zeros((nt, m))
    if disturbance == "cancel":
        u_d = -np.einsum("atij,atj->ti", G, design.disturbance_derivatives(times))
    return GainTable(times=times, K=data.K, F=F, u_d=u_d, G=G, A=data.A, B=data.B, mode=disturbance)


def frozen_time_table(plant: LTVPlant, polynomials, times) -> GainTable:
    """Table of the frozen-time pole-placement baseline.

    Gains from :func:`~l1coord.ltv.canonical.frozen_time_gain`.

    No feed-forward and no disturbance term.
    """
    times = as_vector("times", times)
    K = frozen_time_gain(plant, polynomials, times)
    nt, m, n = K.shape
    return GainTable(
        times=times,
        K=K,
        F=np.zeros((nt, m, m)),
        u_d=np.zeros((nt, m)),
        G=np.zeros((1, nt, m, n)),
        A=plant.values("A", times),
        B=plant.values("B", times),
        mode="ignore",
    )


@njit
def table_row(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """Kernel: linear interpolation of a packed :class:`GainTable` row at ``t`` (clamped).

    A ``numba.njit`` function, so that kernels such as :func:`table_control` can call it.
    """
    nt = int(p[0])
    n = int(p[1])
    m = int(p[2])
    q = int(p[3])
    length = m * n + m * m + m + q * m * n + n * n + n * m
    s = (t - p[4]) / p[5]
    if s <= 0.0:
        i, f = 0, 0.0
    elif s >= nt - 1:
        i, f = nt - 2, 1.0
    else:
        i = int(s)
        f = s - i
    a = _HEADER + i * length
    b = a + length
    for k in range(length):
        out[k] = (1.0 - f) * p[a + k] + f * p[b + k]


def table_control(
    t: float,
    x: np.ndarray,
    r: np.ndarray,
    dest: np.ndarray,
    p: np.ndarray,
    row: np.ndarray,
    u: np.ndarray,
) -> None:
    """Kernel: ``u = -K x + F r + u_d - sum_a G_a dest[a]`` from a packed table.

    ``dest`` is ``(q, n)`` (filtered disturbance derivatives; ignored unless the table's mode
    is ``"estimate"``), ``row`` a scratch array of the row length.
    """
    n = int(p[1])
    m = int(p[2])
    q = int(p[3])
    mode = int(p[6])
    table_row(t, p, row)
    oF = m * n
    od = oF + m * m
    oG = od + m
    for i in range(m):
        acc = row[od + i]
        for j in range(n):
            acc -= row[i * n + j] * x[j]
        for j in range(m):
            acc += row[oF + i * m + j] * r[j]
        if mode == 2:
            for a in range(q):
                for j in range(n):
                    acc -= row[oG + (a * m + i) * n + j] * dest[a, j]
        u[i] = acc


@dataclass(frozen=True, eq=False)
class ReferenceResult:
    """Result of :func:`simulate_reference`.

    Attributes
    ----------
    t : (k,)
    x : (k, n)
    u : (k, m)
    xhat, d_hat : (k, n) or None
        Predictor state and held estimate (with an estimator).
    d_filtered : (k, n, N) or None
        Filter states ``d_f^(a)`` (with an estimator).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    xhat: np.ndarray | None = None
    d_hat: np.ndarray | None = None
    d_filtered: np.ndarray | None = None


def simulate_reference(
    plant: LTVPlant,
    table: GainTable,
    x0,
    t_span,
    *,
    t_eval=None,
    reference=None,
    estimator: DisturbanceEstimator | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "DOP853",
) -> ReferenceResult:
    """Closed-loop reference simulation with :func:`scipy.integrate.solve_ivp`.

    Plant ``x' = A(t) x + B(t) u + d(t)`` from the plant's callables (``d`` omitted when the
    plant has none); control from cubic splines of ``table``.  With ``estimator`` (table mode
    ``"estimate"``) the predictor and filter of :mod:`.estimator` run alongside, and the
    estimate is updated at ``t0 + i T_s``.

    Parameters
    ----------
    plant : LTVPlant
    table : GainTable
        Must cover ``t_span``.
    x0 : (n,) initial state
    t_span : (t0, t1)
    t_eval : array_like, optional
        Output times (default: the table grid inside ``t_span``).
    reference : constant or callable, optional
        ``r(t)`` (see :func:`l1coord.ltv.tracking.reference_values`); zero by default.
    estimator : DisturbanceEstimator, optional
    rtol, atol : float
    method : str
        solve_ivp method.

    Raises
    ------
    SimulationError
        The integration fails or the state becomes non-finite (time reported).
    """
    if not isinstance(plant, LTVPlant):
        raise ParameterTypeError(describe("plant", "an LTVPlant", plant))
    if not isinstance(table, GainTable):
        raise ParameterTypeError(describe("table", "a GainTable", table))
    nt, n, m, q = table.shape
    if n != plant.n_states or m != plant.n_inputs:
        raise ShapeError(
            describe(
                "table", f"a table for n={plant.n_states}, m={plant.n_inputs}", f"n={n}, m={m}"
            )
        )
    x0 = as_vector("x0", x0, n)
    t0, t1 = float(t_span[0]), float(t_span[1])
    if not (table.times[0] <= t0 < t1 <= table.times[-1] + 1e-12):
        raise ValidationError(
            describe("t_span", f"inside the table [{table.times[0]}, {table.times[-1]}]", t_span)
        )
    positive("rtol", rtol)
    positive("atol", atol)
    if (table.mode == "estimate") != (estimator is not None):
        raise ValidationError(
            describe(
                "estimator", "an estimator exactly when the table mode is 'estimate'", estimator
            )
        )
    if estimator is not None:
        if not isinstance(estimator, DisturbanceEstimator) or estimator.n_states != n:
            raise ParameterTypeError(
                describe("estimator", f"a DisturbanceEstimator for n={n}", estimator)
            )
        if estimator.filter_order < q:
            raise ValidationError(
                describe(
                    "estimator.filter_order",
                    f"at least {q} (derivatives up to order {q - 1} are "
                    "needed by the cancellation)",
                    estimator.filter_order,
                )
            )
    if t_eval is None:
        t_eval = table.times[(table.times >= t0) & (table.times <= t1)]
    t_eval = as_vector("t_eval", t_eval)
    ref = (
        (lambda tt: np.zeros(m))
        if reference is None
        else (lambda tt: reference_values(reference, np.array([tt]), m)[0])
    )
    spl = {
        name: scipy.interpolate.CubicSpline(table.times, getattr(table, name), axis=0)
        for name in ("K", "F", "u_d")
    }
    spl["G"] = scipy.interpolate.CubicSpline(table.times, table.G, axis=1)
    has_d = plant.d is not None

    def control(tt: float, x: np.ndarray, dest: np.ndarray | None) -> np.ndarray:
        u = -spl["K"](tt) @ x + spl["F"](tt) @ ref(tt) + spl["u_d"](tt)
        if dest is not None:
            u = u - np.einsum("aij,aj->i", spl["G"](tt), dest[:q])
        return u

    def plant_rhs(tt: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        A = np.asarray(plant.A(tt), dtype=np.float64).reshape(n, n)
        B = np.asarray(plant.B(tt), dtype=np.float64).reshape(n, m)
        dx = A @ x + B @ u
        if has_d:
            dx = dx + np.asarray(plant.d(tt), dtype=np.float64).reshape(n)
        return dx, A @ x + B @ u

    def fail(sol, tt):
        raise SimulationError(
            f"reference simulation failed near t={float(tt)!r}: {sol.message}", time=float(tt)
        )

    if estimator is None:

        def rhs(tt, x):
            return plant_rhs(tt, x, control(tt, x, None))[0]

        sol = scipy.integrate.solve_ivp(
            rhs, (t0, t1), x0, method=method, t_eval=t_eval, rtol=rtol, atol=atol
        )
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            fail(sol, sol.t[-1] if sol.t.size else t0)
        X = sol.y.T
        U = np.array([control(tt, x, None) for tt, x in zip(sol.t, X)]).reshape(-1, m)
        return ReferenceResult(t=sol.t, x=X, u=U)

    N = estimator.filter_order
    Af, bf = estimator.filter_matrices()
    adapt = estimator.adaptation_matrix()
    A_s = estimator.A_s

    def rhs_est(tt, s, d_hat):
        x, xh, eta = s[:n], s[n : 2 * n], s[2 * n :].reshape(n, N)
        u = control(tt, x, eta.T)
        dx, model = plant_rhs(tt, x, u)
        dxh = model + d_hat + A_s @ (xh - x)
        deta = eta @ Af.T + np.outer(d_hat, bf)
        return np.concatenate([dx, dxh, deta.ravel()])

    n_samples = int(np.floor((t1 - t0) / estimator.T_s + 1e-9))
    edges = [t0 + i * estimator.T_s for i in range(n_samples + 1)]
    if edges[-1] < t1 - 1e-12:
        edges.append(t1)
    state = np.concatenate([x0, x0, np.zeros(n * N)])
    out_t, out_s, out_dh = [], [], []
    for a, b in zip(edges[:-1], edges[1:]):
        d_hat = adapt @ (state[n : 2 * n] - state[:n])
        last = b == edges[-1]
        sel = t_eval[(t_eval >= a) & ((t_eval < b) | (last & (t_eval <= b)))]
        seg = np.unique(np.concatenate([sel, [b]]))
        sol = scipy.integrate.solve_ivp(
            rhs_est, (a, b), state, method=method, rtol=rtol, atol=atol, t_eval=seg, args=(d_hat,)
        )
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            fail(sol, a)
        keep = np.isin(sol.t, sel)
        if np.any(keep):
            out_t.append(sol.t[keep])
            out_s.append(sol.y.T[keep])
            out_dh.append(np.broadcast_to(d_hat, (int(keep.sum()), n)))
        state = sol.y[:, -1]
    T_ = np.concatenate(out_t)
    S = np.concatenate(out_s)
    DH = np.concatenate(out_dh)
    X, XH, ETA = S[:, :n], S[:, n : 2 * n], S[:, 2 * n :].reshape(-1, n, N)
    U = np.array([control(tt, x, eta.T) for tt, x, eta in zip(T_, X, ETA)]).reshape(-1, m)
    return ReferenceResult(t=T_, x=X, u=U, xhat=XH, d_hat=DH, d_filtered=ETA)
