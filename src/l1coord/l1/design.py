"""Design checks for L1 adaptive controllers.

* :func:`l1_stability_lambda` -- the L1-norm stability condition of the state-feedback
  L1 controller with matched uncertainty (Cao and Hovakimyan, IEEE TAC 53(2), 2008,
  and Hovakimyan and Cao, *L1 Adaptive Control Theory*, SIAM 2010, chapter 2):
  ``lambda = ||G||_L1 L < 1`` with ``G(s) = (sI - A_m)^-1 b (1 - C(s))``.
* :func:`min_filter_bandwidth` -- the smallest filter bandwidth ``k`` meeting it.
* :func:`check_input_condition` -- the sign condition of dissertation chapter 2,
  Assumption 2.2.1 with the sign that the analysis needs: the symmetric part of
  ``-(df/du) B_m^-1 W`` is positive definite on an operating box.  (The printed
  assumption asks for ``(df/du) B_m^-1 W`` positive definite, which the chapter's own
  example, with ``W = -I``, violates.  The printed (2.3.35) agrees with the printed
  assumption but inherits a sign slip of (2.3.30): differentiating (2.3.7) gives
  ``u_ref' = B_m^-1 k_g r' - B_m^-1 nu_ref'``, hence
  ``u_ref' = B_m^-1 k_g r' + k B_m^-1 W psi_ref`` with (2.3.34); (2.3.81) carries this
  sign, and with it the bound needs the minus sign in the condition.)
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .._validate import (
    as_array,
    as_square,
    as_vector,
    check_hurwitz,
    check_nonsingular,
    finite_float,
    positive,
    positive_int,
)
from ..errors import L1CoordError, ParameterTypeError, ShapeError, ValidationError, describe
from ..lti import StateSpace
from .norm import l1_norm, to_stable_state_space

__all__ = [
    "BandwidthSearch",
    "InputConditionCheck",
    "L1StabilityCheck",
    "check_input_condition",
    "first_order_filter",
    "l1_stability_lambda",
    "min_filter_bandwidth",
]

#: Relative tolerance of the L1 norms inside the design checks.
_NORM_RTOL = 1e-7


# --------------------------------------------------------------------------- L1 condition


@dataclass(frozen=True)
class L1StabilityCheck:
    """Result of :func:`l1_stability_lambda`.

    Attributes
    ----------
    lambda_ : float
        ``||G||_L1 L``.
    g_norm : float
        ``||G||_L1`` with ``G(s) = (sI - A_m)^-1 b (1 - C(s))``.
    lipschitz : float
        The given ``L``.
    satisfied : bool
        ``lambda_ < 1``.
    """

    lambda_: float
    g_norm: float
    lipschitz: float
    satisfied: bool

    def __post_init__(self):
        for name in ("lambda_", "g_norm", "lipschitz"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0:
                raise ValidationError(describe(name, "a finite non-negative number", value))
            object.__setattr__(self, name, value)
        object.__setattr__(self, "satisfied", bool(self.satisfied))

    def __str__(self) -> str:
        verdict = "satisfied" if self.satisfied else "NOT satisfied"
        return (
            f"L1 stability condition {verdict}: lambda = ||G||_L1 L = "
            f"{self.g_norm:.6g} * {self.lipschitz:.6g} = {self.lambda_:.6g} "
            f"({'<' if self.satisfied else '>='} 1)"
        )


def first_order_filter(bandwidth: float) -> StateSpace:
    """First-order low-pass filter ``C(s) = k / (s + k)`` with bandwidth ``k > 0``."""
    k = positive("bandwidth", bandwidth)
    return StateSpace([[-k]], [[k]], [[1.0]])


def _check_filter(name: str, system) -> StateSpace:
    """A stable, strictly proper SISO filter with ``C(0) = 1``."""
    ss = to_stable_state_space(system, name=name)
    if (ss.n_inputs, ss.n_outputs) != (1, 1):
        raise ShapeError(
            describe(
                name,
                "a SISO filter (1 input, 1 output)",
                f"{ss.n_inputs} inputs, {ss.n_outputs} outputs",
            )
        )
    if ss.D[0, 0] != 0.0:
        raise ValidationError(
            describe(name, "a strictly proper filter (zero feed-through)", f"D = {ss.D[0, 0]!r}")
        )
    dc = float(ss.dc_gain()[0, 0]) if ss.n_states else 0.0
    if abs(dc - 1.0) > 1e-8:
        raise ValidationError(
            describe(name, "a filter with unit DC gain C(0) = 1", f"C(0) = {dc!r}")
        )
    return ss


def _plant_part(A_m, b) -> StateSpace:
    """``(sI - A_m)^-1 b`` with all states as outputs."""
    A_m = as_square("A_m", A_m)
    check_hurwitz("A_m", A_m)
    n = A_m.shape[0]
    raw_b = b
    if np.ndim(raw_b) == 2 and 1 in np.shape(raw_b):
        raw_b = np.reshape(raw_b, -1)
    b = as_vector("b", raw_b, n)
    return StateSpace(A_m, b[:, None], np.eye(n))


def _lipschitz(value) -> float:
    out = finite_float("L", value)
    if out < 0:
        raise ValidationError(describe("L", "a non-negative number", value))
    return out


def _lambda(plant: StateSpace, filt: StateSpace, L: float) -> L1StabilityCheck:
    one_minus_c = StateSpace(filt.A, filt.B, -filt.C, 1.0 - filt.D)
    g_norm = l1_norm(plant @ one_minus_c, rtol=_NORM_RTOL)
    lam = g_norm * L
    return L1StabilityCheck(lam, g_norm, L, lam < 1.0)


def l1_stability_lambda(A_m, b, filter, L: float) -> L1StabilityCheck:  # noqa: A002
    """L1 stability condition ``lambda = ||G||_L1 L < 1`` of the state-feedback L1 controller.

    .. math::

        G(s) = (sI - A_m)^{-1} b\\,(1 - C(s)), \\qquad
        \\lambda = \\|G\\|_{\\mathcal{L}_1} L

    (Cao and Hovakimyan 2008; SISO plant with matched uncertainty
    ``theta^T x`` and ``L = max_(theta in Theta) ||theta||_1``).  The L1 norm of the
    ``n x 1`` system ``G`` is its maximum row sum, computed by
    :func:`l1coord.l1.norm.l1_norm` to a relative tolerance of ``1e-7``.

    Parameters
    ----------
    A_m : (n, n) array_like
        Hurwitz desired state matrix.
    b : (n,) array_like
        Input vector.
    filter : LTI system
        Low-pass filter ``C(s)``: stable, strictly proper, SISO, ``C(0) = 1`` (anything
        :func:`l1coord.lti.as_state_space` accepts).
    L : float
        Lipschitz bound of the uncertainty (``>= 0``).

    Returns
    -------
    L1StabilityCheck
        ``lambda_``, ``g_norm``, ``lipschitz`` and ``satisfied`` (``lambda_ < 1``).

    Raises
    ------
    ValidationError, ShapeError, ParameterTypeError
        Non-Hurwitz ``A_m``, wrong shapes, a filter that is unstable, improper, not
        strictly proper, not SISO or without unit DC gain, a negative ``L``.
    """
    plant = _plant_part(A_m, b)
    filt = _check_filter("filter", filter)
    return _lambda(plant, filt, _lipschitz(L))


@dataclass(frozen=True, eq=False)
class BandwidthSearch:
    """Result of :func:`min_filter_bandwidth`.

    Attributes
    ----------
    found : bool
        Whether a bandwidth in the range meets ``lambda < 1``.
    bandwidth : float or None
        The bandwidth returned (``lambda < 1`` there); ``None`` when not found.
    lambda_ : float or None
        ``lambda`` at ``bandwidth``.
    lower : float or None
        Largest bandwidth checked below ``bandwidth`` with ``lambda >= 1``
        (``bandwidth / lower <= 1 + rtol``); ``None`` when ``bandwidth`` is the lower end
        of the range or nothing was found.
    scanned_bandwidths, scanned_lambdas : ndarray
        The log-spaced scan.
    message : str
        A sentence saying what was found.
    """

    found: bool
    bandwidth: float | None
    lambda_: float | None
    lower: float | None
    scanned_bandwidths: np.ndarray
    scanned_lambdas: np.ndarray
    message: str

    def __post_init__(self):
        if self.found and self.bandwidth is None:
            raise ValidationError(describe("bandwidth", "a number when found is True", None))
        for name in ("scanned_bandwidths", "scanned_lambdas"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __str__(self) -> str:
        return self.message


def _bandwidth_range(value) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ParameterTypeError(describe("bandwidth_range", "a pair (low, high)", value)) from None
    lo = positive("bandwidth_range", lo)
    hi = positive("bandwidth_range", hi)
    if not lo < hi:
        raise ValidationError(describe("bandwidth_range", "low < high", value))
    return lo, hi


def min_filter_bandwidth(
    A_m,
    b,
    L: float,
    *,
    filter_factory: Callable[[float], object] | None = None,
    bandwidth_range: tuple[float, float] = (0.1, 1e4),
    rtol: float = 1e-3,
    n_scan: int = 25,
) -> BandwidthSearch:
    """Smallest filter bandwidth ``k`` with ``lambda(k) = ||G_k||_L1 L < 1``.

    ``G_k(s) = (sI - A_m)^-1 b (1 - C_k(s))`` with ``C_k = filter_factory(k)``
    (default ``k / (s + k)``, :func:`first_order_filter`); see :func:`l1_stability_lambda`.

    Method: ``lambda`` is evaluated on ``n_scan`` log-spaced bandwidths spanning
    ``bandwidth_range``.  The first scanned bandwidth with ``lambda < 1`` and the
    scanned one before it bracket the crossing, which bisection (in ``log k``) narrows
    until ``upper / lower <= 1 + rtol``; the upper end is returned.  ``lambda(k)`` need not
    be monotone, so the result is the smallest crossing at the scan's resolution (a dip
    below 1 narrower than a scan interval is not seen).  If the lowest scanned bandwidth
    already satisfies the condition it is returned, and the message says that a
    smaller one may satisfy it too.

    Parameters
    ----------
    A_m : (n, n) array_like
        Hurwitz desired state matrix.
    b : (n,) array_like
        Input vector.
    L : float
        Lipschitz bound of the uncertainty (``>= 0``).
    filter_factory : callable, optional
        ``k -> C_k(s)``, returning an LTI system that :func:`l1_stability_lambda` accepts.
    bandwidth_range : (float, float), optional
        ``(low, high)``, ``0 < low < high`` (default ``(0.1, 1e4)``).
    rtol : float, optional
        Relative resolution of the returned bandwidth (default ``1e-3``).
    n_scan : int, optional
        Number of scanned bandwidths (default 25, at least 2).

    Returns
    -------
    BandwidthSearch
        With ``found=False`` and a message saying so when no scanned bandwidth in the
        range meets the condition (no exception is raised in that case).
    """
    plant = _plant_part(A_m, b)
    L = _lipschitz(L)
    lo, hi = _bandwidth_range(bandwidth_range)
    rtol = positive("rtol", rtol)
    n_scan = positive_int("n_scan", n_scan)
    if n_scan < 2:
        raise ValidationError(describe("n_scan", "an integer of at least 2", n_scan))
    if filter_factory is None:
        factory: Callable[[float], object] = first_order_filter
    elif callable(filter_factory):
        factory = filter_factory
    else:
        raise ParameterTypeError(
            describe(
                "filter_factory", "a callable k -> filter or None", type(filter_factory).__name__
            )
        )

    def lam(k: float) -> float:
        try:
            filt = factory(k)
        except L1CoordError:
            raise
        except Exception as exc:  # a user factory failing on a bandwidth
            raise ValidationError(
                describe(
                    "filter_factory",
                    f"a callable that builds a filter for bandwidth {k!r}",
                    repr(exc),
                )
            ) from exc
        return _lambda(plant, _check_filter("filter_factory", filt), L).lambda_

    ks = np.geomspace(lo, hi, n_scan)
    lams = np.empty(n_scan)
    first = None
    for idx, k in enumerate(ks):
        lams[idx] = lam(float(k))
        if lams[idx] < 1.0:
            first = idx
            break
    scanned = slice(0, n_scan if first is None else first + 1)
    if first is None:
        return BandwidthSearch(
            False,
            None,
            None,
            None,
            ks,
            lams,
            f"no filter bandwidth in [{lo:.6g}, {hi:.6g}] meets the L1 stability condition "
            f"||G||_L1 L < 1 for L = {L:.6g}: the smallest lambda on the scan is "
            f"{lams.min():.6g} at k = {ks[np.argmin(lams)]:.6g} (reduce L, change A_m or the "
            "filter, or widen the range)",
        )
    if first == 0:
        return BandwidthSearch(
            True,
            float(ks[0]),
            float(lams[0]),
            None,
            ks[scanned],
            lams[scanned],
            f"the L1 stability condition holds already at the lower end of the range, "
            f"k = {ks[0]:.6g} (lambda = {lams[0]:.6g}); a smaller bandwidth may satisfy it too",
        )
    k_lo, k_hi, lam_hi = float(ks[first - 1]), float(ks[first]), float(lams[first])
    while k_hi / k_lo > 1.0 + rtol:
        k_mid = math.sqrt(k_lo * k_hi)
        lam_mid = lam(k_mid)
        if lam_mid < 1.0:
            k_hi, lam_hi = k_mid, lam_mid
        else:
            k_lo = k_mid
    return BandwidthSearch(
        True,
        k_hi,
        lam_hi,
        k_lo,
        ks[scanned],
        lams[scanned],
        f"smallest filter bandwidth meeting ||G||_L1 L < 1 (L = {L:.6g}): k = {k_hi:.6g} "
        f"(lambda = {lam_hi:.6g}; lambda >= 1 at k = {k_lo:.6g})",
    )


# --------------------------------------------------------------------- input sign condition


@dataclass(frozen=True, eq=False)
class InputConditionCheck:
    """Result of :func:`check_input_condition`.

    Attributes
    ----------
    holds : bool
        The symmetric part of ``-(df/du) B_m^-1 W`` is positive definite at every grid
        point.
    min_eigenvalue : float
        Smallest eigenvalue of that symmetric part over the grid.
    worst_x, worst_u : ndarray
        The grid point where it is smallest.
    failing_x : (k, n) ndarray
        States of the ``k`` grid points where the condition fails.
    failing_u : (k, m) ndarray
        Inputs of those points.
    failing_eigenvalues : (k,) ndarray
        Smallest eigenvalue at each failing point.
    n_points : int
        Number of grid points evaluated.
    t : float
        Time at which the plant was evaluated.
    """

    holds: bool
    min_eigenvalue: float
    worst_x: np.ndarray
    worst_u: np.ndarray
    failing_x: np.ndarray
    failing_u: np.ndarray
    failing_eigenvalues: np.ndarray
    n_points: int
    t: float

    def __post_init__(self):
        for name in ("worst_x", "worst_u", "failing_x", "failing_u", "failing_eigenvalues"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if (
            self.failing_x.shape[0] != self.failing_u.shape[0]
            or self.failing_x.shape[0] != self.failing_eigenvalues.shape[0]
        ):
            raise ShapeError(
                describe(
                    "failing_x",
                    "as many rows as failing_u and failing_eigenvalues",
                    self.failing_x.shape,
                )
            )
        if bool(self.holds) != (self.failing_x.shape[0] == 0):
            raise ValidationError(describe("holds", "True exactly when no point fails", self.holds))
        object.__setattr__(self, "holds", bool(self.holds))

    @property
    def n_failing(self) -> int:
        return int(self.failing_x.shape[0])

    def __str__(self) -> str:
        def fmt(arr: np.ndarray) -> str:
            return np.array2string(arr, precision=4, separator=", ")

        head = (
            "input sign condition (symmetric part of -(df/du) B_m^-1 W positive definite) "
            f"at t = {self.t:g}: "
        )
        head += (
            f"holds at all {self.n_points} grid points"
            if self.holds
            else f"FAILS at {self.n_failing} of {self.n_points} grid points"
        )
        lines = [
            head,
            f"  minimum eigenvalue {self.min_eigenvalue:.6g} at x = "
            f"{fmt(self.worst_x)}, u = {fmt(self.worst_u)}",
        ]
        if not self.holds:
            spans = [
                f"x{i + 1} in [{lo:.4g}, {hi:.4g}]"
                for i, (lo, hi) in enumerate(zip(self.failing_x.min(0), self.failing_x.max(0)))
            ]
            spans += [
                f"u{i + 1} in [{lo:.4g}, {hi:.4g}]"
                for i, (lo, hi) in enumerate(zip(self.failing_u.min(0), self.failing_u.max(0)))
            ]
            lines.append("  failing points lie within " + ", ".join(spans))
            order = np.argsort(self.failing_eigenvalues)[:5]
            lines.append(f"  {order.size} worst failing points (eigenvalue: x, u):")
            lines += [
                f"    {self.failing_eigenvalues[k]:.4g}: {fmt(self.failing_x[k])}, "
                f"{fmt(self.failing_u[k])}"
                for k in order
            ]
        return "\n".join(lines)


def _box(name: str, value, n: int) -> np.ndarray:
    box = as_array(name, value, ndim=2) if np.ndim(value) == 2 else None
    if box is None or box.shape != (n, 2):
        raise ShapeError(
            describe(name, f"{n} (low, high) pairs, shape ({n}, 2)", f"shape {np.shape(value)}")
        )
    if np.any(box[:, 0] > box[:, 1]):
        raise ValidationError(describe(name, "low <= high in every row", box.tolist()))
    return box


def _grid_counts(n_grid, size: int) -> list[int]:
    if isinstance(n_grid, numbers.Integral) and not isinstance(n_grid, bool):
        counts = [positive_int("n_grid", n_grid)] * size
    elif isinstance(n_grid, (Sequence, np.ndarray)) and not isinstance(n_grid, str):
        if len(n_grid) != size:
            raise ShapeError(
                describe("n_grid", f"an int or {size} ints (states, then inputs)", n_grid)
            )
        counts = [positive_int("n_grid", c) for c in n_grid]
    else:
        raise ParameterTypeError(describe("n_grid", "a positive int or a sequence of them", n_grid))
    return counts


def _plant_attrs(plant):
    if hasattr(plant, "derivative_kernel"):  # an l1coord plant (AbstractPlant)

        def kernel(t, x, u, p, dx):
            dx[:] = plant.derivative(t, x, u)

        n, m = int(plant.n_states), int(plant.n_inputs)
        out_idx = plant.output_index
        if out_idx is None:
            raise ValidationError(
                describe(
                    "plant",
                    "a plant whose output is a selection of states (output_index)",
                    type(plant).__name__,
                )
            )
        return (
            kernel,
            np.asarray(plant.params, dtype=float).copy(),
            np.array(out_idx, dtype=np.int64),
            n,
            m,
        )
    missing = [
        a
        for a in ("derivative", "params", "output_index", "n_states", "n_inputs")
        if not hasattr(plant, a)
    ]
    if missing:
        raise ParameterTypeError(
            describe(
                "plant",
                "an object with attributes derivative, params, output_index, n_states, n_inputs",
                type(plant).__name__,
                hint=f"missing {missing}",
            )
        )
    if not callable(plant.derivative):
        raise ParameterTypeError(
            describe(
                "plant.derivative", "a callable f(t, x, u, p, dx)", type(plant.derivative).__name__
            )
        )
    n = positive_int("plant.n_states", plant.n_states)
    m = positive_int("plant.n_inputs", plant.n_inputs)
    params = np.ascontiguousarray(
        as_array("plant.params", np.atleast_1d(plant.params), ndim=1)
    ).copy()
    try:
        out_idx = tuple(int(i) for i in plant.output_index)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            describe("plant.output_index", "a tuple of ints", plant.output_index)
        ) from None
    if any(not 0 <= i < n for i in out_idx) or len(set(out_idx)) != len(out_idx):
        raise ValidationError(
            describe("plant.output_index", f"distinct state indices in [0, {n})", out_idx)
        )
    if len(out_idx) != m:
        raise ShapeError(
            describe(
                "plant.output_index", f"{m} outputs (as many as inputs, y and u in R^m)", out_idx
            )
        )
    return plant.derivative, params, np.array(out_idx, dtype=np.int64), n, m


def check_input_condition(
    plant,
    B_m,
    W,
    *,
    x_box,
    u_box,
    t: float = 0.0,
    n_grid: int | Sequence[int] = 5,
    fd_step: float | None = None,
    max_points: int = 1_000_000,
) -> InputConditionCheck:
    """Chapter-2 input sign condition on an operating box (Assumption 2.2.1, corrected sign).

    The condition the analysis of chapter 2 needs (with the sign of (2.3.7) and
    (2.3.81), which the printed Assumption 2.2.1 lacks; see the module docstring) is
    that

    .. math::

        M(x, u, t) = -\\frac{\\partial f}{\\partial u}(x, u, t)\\, B_m^{-1} W,
        \\qquad \\lambda_{min}\\big((M + M^T)/2\\big) > 0,

    where ``f`` is the output derivative ``y' = f(...)``, i.e. the rows
    ``plant.output_index`` of the plant derivative.  It holds on an operating region
    only, so it is checked on a user-given box.

    Grid: a uniform tensor grid over the box, ``n_grid`` points per component including
    both ends (components ordered states first, then inputs; a component with
    ``low == high`` gets one point, ``n_grid = 1`` takes the midpoint).  Jacobian: central
    finite differences in each input, step ``fd_step * max(1, |u_j|)`` (default
    ``fd_step = eps^(1/3) ~ 6e-6``, error of order ``fd_step^2`` times the third
    derivative).

    Parameters
    ----------
    plant : object
        With attributes ``derivative`` (kernel ``f(t, x, u, p, dx)`` writing ``dx`` in
        place), ``params`` (float64 array), ``output_index`` (tuple of ``m`` ints),
        ``n_states`` and ``n_inputs`` (``= m``).
    B_m : (m, m) array_like
        Nonsingular input matrix of the predictor.
    W : (m, m) array_like
        Hurwitz filter matrix of ``C(s) = -(sI - kW)^-1 kW``.
    x_box : (n, 2) array_like
        ``(low, high)`` per state.
    u_box : (m, 2) array_like
        ``(low, high)`` per input.
    t : float, optional
        Time at which ``f`` is evaluated (default 0).
    n_grid : int or sequence of int, optional
        Points per component (default 5), or one count per component.
    fd_step : float, optional
        Relative finite-difference step.
    max_points : int, optional
        Refuse grids with more points than this (default ``1e6``).

    Returns
    -------
    InputConditionCheck
        Whether it holds, the minimum eigenvalue and its point, and every failing point.
    """
    deriv, params, out_idx, n, m = _plant_attrs(plant)
    B_m = as_square("B_m", B_m, m)
    check_nonsingular("B_m", B_m)
    W = as_square("W", W, m)
    check_hurwitz("W", W)
    x_box = _box("x_box", x_box, n)
    u_box = _box("u_box", u_box, m)
    t = finite_float("t", t)
    step = np.finfo(float).eps ** (1.0 / 3.0) if fd_step is None else positive("fd_step", fd_step)
    max_points = positive_int("max_points", max_points)
    counts = _grid_counts(n_grid, n + m)

    bounds = np.vstack([x_box, u_box])
    axes = []
    for (low, high), c in zip(bounds, counts):
        if low == high:
            axes.append(np.array([low]))
        elif c == 1:
            axes.append(np.array([0.5 * (low + high)]))
        else:
            axes.append(np.linspace(low, high, c))
    total = math.prod(a.size for a in axes)
    if total > max_points:
        raise ValidationError(
            describe(
                "n_grid",
                f"a grid of at most max_points={max_points} points",
                f"{total} points from counts {counts}",
                hint="use fewer points per component, or one point "
                "for components that do not matter",
            )
        )
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n + m)

    right = np.linalg.solve(B_m, W)  # B_m^-1 W
    dx_plus = np.empty(n)
    dx_minus = np.empty(n)
    x = np.empty(n)
    u = np.empty(m)
    jac = np.empty((m, m))
    min_eigs = np.empty(points.shape[0])
    for idx, point in enumerate(points):
        x[:] = point[:n]
        for j in range(m):
            u[:] = point[n:]
            delta = step * max(1.0, abs(u[j]))
            u[j] = point[n + j] + delta
            deriv(t, x, u, params, dx_plus)
            u[j] = point[n + j] - delta
            deriv(t, x, u, params, dx_minus)
            jac[:, j] = (dx_plus[out_idx] - dx_minus[out_idx]) / (2.0 * delta)
        if not np.all(np.isfinite(jac)):
            raise ValidationError(
                describe(
                    "plant",
                    "a derivative that is finite on the box",
                    f"non-finite df/du at x = {point[:n].tolist()}, u = {point[n:].tolist()}",
                )
            )
        M = -jac @ right
        min_eigs[idx] = np.linalg.eigvalsh(0.5 * (M + M.T))[0]
    worst = int(np.argmin(min_eigs))
    fail = min_eigs <= 0.0
    return InputConditionCheck(
        holds=not bool(fail.any()),
        min_eigenvalue=float(min_eigs[worst]),
        worst_x=points[worst, :n],
        worst_u=points[worst, n:],
        failing_x=points[fail, :n],
        failing_u=points[fail, n:],
        failing_eigenvalues=min_eigs[fail],
        n_points=int(points.shape[0]),
        t=t,
    )
