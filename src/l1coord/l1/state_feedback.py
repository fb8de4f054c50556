"""State-feedback L1 adaptive controllers of the literature that chapter 2 builds on.

Two controllers on the compiled engine, both measuring the whole plant state:

* :class:`L1StateFeedback` -- the piecewise-constant law with matched and unmatched
  uncertainty of E. Xargay, N. Hovakimyan and C. Cao, "L1 adaptive controller for
  multi-input multi-output systems in the presence of nonlinear unmatched
  uncertainties", Proc. ACC 2010 (also Hovakimyan and Cao, *L1 Adaptive Control
  Theory*, SIAM 2010, section 3.3).  Plant and controller:

  .. math::

      \\dot x &= A_m x + B_m(\\omega u + f_1(t, x, z)) + B_{um} f_2(t, x, z), \\\\
      \\dot{\\hat x} &= A_m \\hat x + B_m(\\omega_0 u + \\hat\\sigma_1) + B_{um}\\hat\\sigma_2,
          \\qquad \\hat x(0) = x(0), \\\\
      \\begin{bmatrix}\\hat\\sigma_1\\\\ \\hat\\sigma_2\\end{bmatrix}(t) &=
          -B^{-1}\\Phi(T_s)^{-1} e^{A_m T_s}\\tilde x(iT_s),\\quad t\\in[iT_s,(i+1)T_s),
          \\qquad B = [B_m\\ B_{um}],\\ \\tilde x = \\hat x - x, \\\\
      u(s) &= -K D(s)\\big(\\omega_0 u + \\hat\\sigma_1 + H_m^{-1}(s)H_{um}(s)\\hat\\sigma_2
          - K_g r\\big),

  with ``H_m = C (sI - A_m)^-1 B_m``, ``H_um = C (sI - A_m)^-1 B_um`` and
  ``K_g = -(C A_m^-1 B_m)^-1``.

* :class:`L1ProjectionStateFeedback` -- the projection-based law of C. Cao and
  N. Hovakimyan, IEEE TAC 53(2), 2008, for the SISO matched plant
  ``x' = A_m x + b (omega u + theta^T x + sigma)``.

Hybrid timing (docs/kernels.md): the control is held over each integration step ``h``;
the predictor, the filter, the unmatched compensator and the desired system advance by
their exact zero-order-hold matrices; the piecewise-constant law runs every ``T_s``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.signal
from numba import njit

from .._validate import (
    as_array,
    as_square,
    as_vector,
    check_hurwitz,
    check_nonsingular,
    positive,
    positive_int,
    steps_per,
)
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..lti import StateSpace, as_state_space, zoh_matrices
from ..sim.codegen import Kernel
from ..sim.layout import BoundLayout, Layout, layout_constants
from .phi import phi_inverse
from .projection import ProjectionBound, project

__all__ = [
    "FilterCheck",
    "L1StateFeedback",
    "L1ProjectionStateFeedback",
    "check_filter_requirements",
    "transmission_zeros",
    "unmatched_basis",
    "UNMATCHED_OPTIONS",
]

#: Options of the unmatched compensation ``H_m^-1(s) H_um(s) sigma2_hat``.
UNMATCHED_OPTIONS = ("dynamic", "dc", "none")
#: Relative size below which a polynomial coefficient counts as zero (exact cancellation).
_POLY_RTOL = 1e-9


# --------------------------------------------------------------------------- helpers


def unmatched_basis(B_m) -> np.ndarray:
    """Orthonormal basis ``B_um`` of the null space of ``B_m^T`` (``B_m^T B_um = 0``).

    Computed with :func:`scipy.linalg.null_space`; shape ``(n, n - m)`` for a full
    column rank ``B_m`` of shape ``(n, m)``.
    """
    B_m = as_array("B_m", np.atleast_2d(B_m), ndim=2)
    return scipy.linalg.null_space(B_m.T)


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


@dataclass(frozen=True)
class FilterCheck:
    """Result of :func:`check_filter_requirements`.

    Attributes
    ----------
    omegas : tuple of float
        Input gains at which ``C(s)`` was checked (a grid including both endpoints).
    max_pole_real : float
        Largest real part of a pole of ``C(s)`` over the grid (``< 0`` when stable).
    worst_omega : float
        Gain at which ``max_pole_real`` occurs.
    max_dc_error : float
        ``max_omega ||C(0) - I||_max``.
    """

    omegas: tuple
    max_pole_real: float
    worst_omega: float
    max_dc_error: float

    @property
    def satisfied(self) -> bool:
        return self.max_pole_real < 0.0 and self.max_dc_error <= 1e-8

    def __str__(self) -> str:
        return (
            f"C(s) = omega K D(s)(I + omega K D(s))^-1 on {len(self.omegas)} gains in "
            f"[{self.omegas[0]:g}, {self.omegas[-1]:g}]: max pole real part "
            f"{self.max_pole_real:.6g} (at omega = {self.worst_omega:g}), max |C(0) - I| "
            f"{self.max_dc_error:.3g}"
        )


def _integrator(m: int) -> StateSpace:
    return StateSpace(np.zeros((m, m)), np.eye(m), np.eye(m))


def _closed_filter(K: np.ndarray, D: StateSpace, omega: float) -> StateSpace:
    """``C_omega(s) = omega K D (I + omega K D)^-1`` in state space.

    With ``D = C_D (sI - A_D)^-1 B_D`` (strictly proper) and ``e = v - omega K D e``:
    ``xi' = (A_D - omega B_D K C_D) xi + B_D v``, output ``omega K C_D xi``.
    """
    A = D.A - omega * D.B @ K @ D.C
    return StateSpace(A, D.B, omega * K @ D.C)


def check_filter_requirements(K, D, omega_range, *, n_grid: int = 101) -> FilterCheck:
    """Check ``C(s) = omega K D(s) (I + omega K D(s))^-1`` over ``omega in [lo, hi]``.

    Requirements (Xargay, Hovakimyan and Cao 2010): ``D(s)`` strictly proper (so
    ``C(s)`` is), ``C(s)`` stable and ``C(0) = I`` for every input gain ``omega`` of the
    known range.  The gains checked are ``n_grid`` evenly spaced points of
    ``[lo, hi]`` (both endpoints included); the poles are the eigenvalues of
    ``A_D - omega B_D K C_D`` (so a non-minimal realisation of ``D`` is judged by its
    own modes).

    Parameters
    ----------
    K : (m, m) array_like or float
        Filter gain.
    D : LTI system
        ``m x m`` strictly proper ``D(s)``.
    omega_range : (float, float)
        ``0 < lo <= hi``.
    n_grid : int
        Number of gains on the grid (at least 2 unless ``lo == hi``).

    Raises
    ------
    ValidationError
        When ``D`` is not strictly proper, or ``C(s)`` is unstable or has ``C(0) != I``
        at some checked gain (the message names the gain).
    """
    D = as_state_space(D, name="D")
    m = D.n_inputs
    K = _gain("K", K, m)
    lo, hi = _omega_range(omega_range)
    if D.n_outputs != m:
        raise ShapeError(describe("D", "a square m x m system", f"{D.n_outputs}x{m}"))
    if np.any(D.D != 0):
        raise ValidationError(
            describe("D", "a strictly proper D(s) (zero feed-through)", f"D = {D.D.tolist()}")
        )
    n_grid = positive_int("n_grid", n_grid)
    omegas = np.linspace(lo, hi, max(n_grid, 2)) if hi > lo else np.array([lo])
    worst, w_worst, dc_err = -np.inf, lo, 0.0
    for w in omegas:
        cw = _closed_filter(K, D, float(w))
        re = float(np.max(np.linalg.eigvals(cw.A).real))
        if re > worst:
            worst, w_worst = re, float(w)
        if re < 0:
            dc_err = max(dc_err, float(np.max(np.abs(cw.dc_gain() - np.eye(m)))))
    chk = FilterCheck(tuple(float(w) for w in omegas), worst, w_worst, dc_err)
    if worst >= 0:
        raise ValidationError(
            describe(
                "K",
                "a filter C(s) = omega K D(s)(I + omega K D(s))^-1 stable for every omega "
                f"in [{lo:g}, {hi:g}]",
                f"a pole with real part {worst:.6g} at omega = {w_worst:g}",
                hint="change K or D(s), or narrow omega_range",
            )
        )
    if dc_err > 1e-8:
        raise ValidationError(
            describe(
                "D",
                "C(0) = I (D(s) with an integrator on every channel, e.g. D(s) = I/s)",
                f"max |C(0) - I| = {dc_err:.3g}",
            )
        )
    return chk


def _gain(name: str, value, m: int) -> np.ndarray:
    if np.ndim(value) == 0 and not isinstance(value, (bool, np.bool_)):
        try:
            return positive(name, float(value)) * np.eye(m)
        except TypeError:
            raise ParameterTypeError(describe(name, "a number or an m x m matrix", value)) from None
    return as_square(name, value, m)


def _omega_range(value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            describe("omega_range", "a pair (lo, hi) of numbers", value)
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValidationError(describe("omega_range", "0 < lo <= hi (finite, known sign)", value))
    return lo, hi


# ---- polynomial transfer matrices (for H_m^-1 H_um) ----------------------------------


def _trim(p: np.ndarray, scale: float) -> np.ndarray:
    p = np.atleast_1d(np.asarray(p, dtype=float))
    nz = np.flatnonzero(np.abs(p) > _POLY_RTOL * scale)
    return p[nz[0] :] if nz.size else np.zeros(1)


def _tf_columns(A, B, C) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """Numerators ``N[i][j]`` and the common denominator of ``C (sI - A)^-1 B``."""
    p, q = C.shape[0], B.shape[1]
    N = [[None] * q for _ in range(p)]
    den = np.poly(A)
    for j in range(q):
        with warnings.catch_warnings():  # leading zeros of strictly proper entries
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            num, _ = scipy.signal.ss2tf(A, B, C, np.zeros((p, q)), input=j)
        num = np.atleast_2d(num)
        for i in range(p):
            N[i][j] = num[i]
    return N, den


def _pdet(M: list[list[np.ndarray]]) -> np.ndarray:
    """Determinant of a polynomial matrix by Laplace expansion (cost O(m!), small m)."""
    m = len(M)
    if m == 1:
        return M[0][0]
    out = np.zeros(1)
    for j in range(m):
        minor = [row[:j] + row[j + 1 :] for row in M[1:]]
        term = np.polymul(M[0][j], _pdet(minor))
        out = np.polyadd(out, term if j % 2 == 0 else -term)
    return out


def _padj(M: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    m = len(M)
    if m == 1:
        return [[np.ones(1)]]
    adj = [[None] * m for _ in range(m)]
    for i in range(m):
        for j in range(m):
            minor = [row[:j] + row[j + 1 :] for k, row in enumerate(M) if k != i]
            c = _pdet(minor)
            adj[j][i] = c if (i + j) % 2 == 0 else -c
    return adj


def _unmatched_compensator(A_m, B_m, B_um, C, filt: StateSpace) -> StateSpace:
    """Proper realisation of ``G_2(s) = F(s) H_m^-1(s) H_um(s)``, ``F`` the control filter.

    ``H_m = N_m / d`` and ``H_um = N_um / d`` share ``d = det(sI - A_m)``, so
    ``H_m^-1 H_um = adj(N_m) N_um / det(N_m)``; with ``F = f / phi`` the numerators of
    ``G_2`` are ``f adj(N_m) N_um`` over ``phi det(N_m)``.  Coefficients below
    ``1e-9`` of the largest are exact cancellations; a numerator of higher degree than
    the denominator means ``F H_m^-1 H_um`` is improper.  Each column is realised by
    :func:`scipy.signal.tf2ss` (controllable form) and the columns are stacked, so the
    realisation is not minimal: its extra modes are the zeros of ``H_m`` and the poles of
    ``A_m`` and ``F``, all stable when the checks pass.
    """
    m, q = B_m.shape[1], B_um.shape[1]
    Nm, _ = _tf_columns(A_m, B_m, C)
    Nu, _ = _tf_columns(A_m, B_um, C)
    Fn, phi = _tf_columns(filt.A, filt.B, filt.C)
    scale = max(float(np.max(np.abs(np.concatenate([p for row in Nm for p in row])))), 1e-300)
    Nm = [[_trim(p, scale) for p in row] for row in Nm]
    det = _trim(_pdet(Nm), max(float(np.abs(_pdet(Nm)).max()), 1e-300))
    if np.all(det == 0):
        raise ValidationError(
            describe(
                "C",
                "H_m(s) = C (sI - A_m)^-1 B_m invertible (not identically singular)",
                "det H_m(s) = 0",
            )
        )
    adj = _padj(Nm)
    den = np.polymul(phi, det)
    blocks = []
    for j in range(q):
        rows = []
        for i in range(m):
            acc = np.zeros(1)
            for k in range(m):
                g = np.zeros(1)
                for l in range(m):
                    g = np.polyadd(g, np.polymul(adj[k][l], Nu[l][j]))
                acc = np.polyadd(acc, np.polymul(Fn[i][k], g))
            rows.append(acc)
        sc = max(max(float(np.abs(r).max()) for r in rows), 1e-300)
        rows = [_trim(r, sc) for r in rows]
        deg = max(r.size - 1 for r in rows)
        if deg > den.size - 1:
            raise ValidationError(
                describe(
                    "unmatched",
                    "a proper K D(s) H_m^-1(s) H_um(s) for unmatched='dynamic'",
                    f"numerator degree {deg} > denominator degree {den.size - 1}",
                    hint="give D(s) a higher relative degree, or use unmatched='dc' or 'none'",
                )
            )
        num = np.zeros((m, den.size))
        for i, r in enumerate(rows):
            num[i, den.size - r.size :] = r
        with warnings.catch_warnings():  # leading zeros are expected, see _trim
            warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
            a, b, c, d = scipy.signal.tf2ss(num, den)
        blocks.append(
            (
                np.atleast_2d(a),
                np.reshape(b, (-1, 1)),
                np.reshape(c, (m, -1)),
                np.reshape(d, (m, 1)),
            )
        )
    A = scipy.linalg.block_diag(*[b[0] for b in blocks])
    B = scipy.linalg.block_diag(*[b[1] for b in blocks])
    Cc = np.hstack([b[2] for b in blocks])
    Dd = np.hstack([b[3] for b in blocks])
    return StateSpace(A, B, Cc, Dd)


# --------------------------------------------------------------------------- kernels

#: Parameters and state of :class:`L1StateFeedback`.  ``sigma1_hat`` and ``sigma2_hat``
#: are adjacent: together they are ``[sigma1; sigma2]`` (``n = m + q`` values).
LAYOUT = Layout(
    name="L1 state feedback",
    sizes=("n", "m", "q", "nd", "n2"),
    params=(
        ("w0", ()),  # omega_0
        ("ad", ("n", "n")),  # e^(A_m h)
        ("pm", ("n", "m")),  # Gamma(h) B_m
        ("pu", ("n", "q")),  # Gamma(h) B_um
        ("ks", ("n", "n")),  # adaptation gain
        ("cu", ("m", "nd")),  # -C_F
        ("fa", ("nd", "nd")),  # filter, discretised
        ("fb", ("nd", "m")),
        ("g0", ("m", "q")),  # H_m(0)^-1 H_um(0) (or zero)
        ("kg", ("m", "m")),  # K_g
        ("c", ("m", "n")),  # C
        ("za", ("n2", "n2")),  # unmatched compensator, discretised
        ("zb", ("n2", "q")),
        ("zc", ("m", "n2")),
        ("zd", ("m", "q")),
    ),
    state=(
        ("xhat", "n", "state"),
        ("sigma1_hat", "m", "input"),
        ("sigma2_hat", "q", "unmatched"),
        ("xi", "nd"),
        ("zeta", "n2"),
        ("x_des", "n", "state"),
        ("y_des", "m", "reference"),
        ("work", "2 * n + nd + n2"),
    ),
)


def sf_init(t, y, ref, pc, cs):
    """``xhat(0) = x(0)``, estimates and filters at rest, ``x_des(0) = x(0)``."""
    n, s_xhat, s_x_des = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(n):
        cs[s_xhat + i] = y[i]
        cs[s_x_des + i] = y[i]


def sf_sample(t, y, ref, pc, cs):
    """Law: ``[sigma1; sigma2] = -B^-1 Phi(T_s)^-1 e^(A_m T_s) (xhat - x)``."""
    n, o_ks, s_xhat, s_sigma1_hat, s_work = layout_constants()
    w = s_work
    for i in range(n):
        cs[w + i] = cs[s_xhat + i] - y[i]
    for i in range(n):  # [sigma1; sigma2]: n values from sigma1_hat on
        s = 0.0
        for j in range(n):
            s += pc[o_ks + i * n + j] * cs[w + j]
        cs[s_sigma1_hat + i] = s


def sf_control(t, y, ref, pc, cs, u):
    """``u = -K C_D xi - (C_2 zeta + D_2 sigma2)``; also ``y_des = C x_des``."""
    n, m, q, nd, n2, o_cu, o_c, o_zc, o_zd = layout_constants()
    s_sigma2_hat, s_xi, s_zeta, s_x_des, s_y_des = layout_constants()
    e = s_xi
    z = s_zeta
    d = s_x_des
    for i in range(m):
        s = 0.0
        for j in range(nd):
            s += pc[o_cu + i * nd + j] * cs[e + j]
        for j in range(n2):
            s += pc[o_zc + i * n2 + j] * cs[z + j]
        for j in range(q):
            s += pc[o_zd + i * q + j] * cs[s_sigma2_hat + j]
        u[i] = s
        c = 0.0
        for j in range(n):
            c += pc[o_c + i * n + j] * cs[d + j]
        cs[s_y_des + i] = c


def sf_advance(t, y, ref, u, pc, cs):
    """Exact step over ``h`` of predictor, filter, compensator and desired system."""
    n, m, q, nd, n2, o_w0, o_ad, o_pm, o_pu, o_fa, o_fb, o_g0, o_kg, o_za, o_zb = layout_constants()
    s_xhat, s_sigma1_hat, s_sigma2_hat, s_xi, s_zeta, s_x_des, s_work = layout_constants()
    w0 = pc[o_w0]
    x = s_xhat
    s1 = s_sigma1_hat
    s2 = s_sigma2_hat
    e = s_xi
    z = s_zeta
    d = s_x_des
    w = s_work
    # predictor and desired system: x+ = Ad x + Phm (omega0 u + sigma1) + Phu sigma2
    for i in range(n):
        a = 0.0
        b = 0.0
        for j in range(n):
            a += pc[o_ad + i * n + j] * cs[x + j]
            b += pc[o_ad + i * n + j] * cs[d + j]
        for j in range(m):
            a += pc[o_pm + i * m + j] * (w0 * u[j] + cs[s1 + j])
            g = 0.0
            for k in range(m):
                g += pc[o_kg + j * m + k] * ref[k]
            b += pc[o_pm + i * m + j] * g
        for j in range(q):
            a += pc[o_pu + i * q + j] * cs[s2 + j]
        cs[w + i] = a
        cs[w + n + i] = b
    for i in range(n):
        cs[x + i] = cs[w + i]
        cs[d + i] = cs[w + n + i]
    # filter: xi+ = Fa xi + Fb (sigma1 + G0 sigma2 - K_g r)
    for i in range(nd):
        s = 0.0
        for j in range(nd):
            s += pc[o_fa + i * nd + j] * cs[e + j]
        for j in range(m):
            v = cs[s1 + j]
            for k in range(q):
                v += pc[o_g0 + j * q + k] * cs[s2 + k]
            for k in range(m):
                v -= pc[o_kg + j * m + k] * ref[k]
            s += pc[o_fb + i * m + j] * v
        cs[w + i] = s
    for i in range(nd):
        cs[e + i] = cs[w + i]
    # unmatched compensator: zeta+ = Za zeta + Zb sigma2
    for i in range(n2):
        s = 0.0
        for j in range(n2):
            s += pc[o_za + i * n2 + j] * cs[z + j]
        for j in range(q):
            s += pc[o_zb + i * q + j] * cs[s2 + j]
        cs[w + i] = s
    for i in range(n2):
        cs[z + i] = cs[w + i]


@dataclass(frozen=True, eq=False)
class L1StateFeedback:
    """L1 state feedback with the piecewise-constant law (Xargay, Hovakimyan, Cao 2010).

    Plant (unknown to the controller; its whole state is measured):
    ``x' = A_m x + B_m (omega u + f1(t, x, z)) + B_um f2(t, x, z)``, ``x`` in R^n,
    ``u`` in R^m, ``B_um`` in R^(n x (n-m)) with ``B_m^T B_um = 0``.  Equations in the
    module docstring.  The reference ``r`` (m channels) is for the performance output
    ``y = C x``; the desired system is ``x_des' = A_m x_des + B_m K_g r``,
    ``y_des = C x_des`` (unit DC gain from ``r`` to ``y_des``).

    Parameters
    ----------
    A_m : (n, n) array_like
        Hurwitz.
    B_m : (n, m) array_like
        Full column rank.
    C : (m, n) array_like
        Performance output; ``C A_m^-1 B_m`` must be nonsingular (``K_g`` exists).
    K : (m, m) array_like or float
        Filter gain (a float ``k`` means ``k I``).
    T_s : float
        Adaptation period.
    omega_0 : float
        Nominal input gain used in the predictor and the filter.
    omega_range : (float, float), optional
        Known range ``[lo, hi]`` of the input gain ``omega`` (``omega I``), ``0 < lo <=
        omega_0 <= hi``; ``(omega_0, omega_0)`` by default.
    B_um : (n, n - m) array_like, optional
        Unmatched input matrix; by default an orthonormal basis of the null space of
        ``B_m^T`` (:func:`unmatched_basis`).  ``B = [B_m B_um]`` must be nonsingular.
    D : LTI system, optional
        ``m x m`` strictly proper ``D(s)``; ``I/s`` by default (then
        ``C(s) = omega K (sI + omega K)^-1``).
    unmatched : {"dynamic", "dc", "none"}
        How ``H_m^-1(s) H_um(s) sigma2_hat`` enters the control:

        * ``"dynamic"`` (default): the full term, realised with the filter as one proper
          system ``K D (I + omega_0 K D)^-1 H_m^-1 H_um`` (``_unmatched_compensator``).
          Needs ``H_m`` square and minimum-phase and the product proper; costs extra
          controller states (the zeros of ``H_m``, poles of ``A_m`` and of the filter, per
          unmatched channel) and, when the product has a feed-through, steps in ``u``
          at each adaptation instant of size ``D_2 Delta sigma2_hat``.
        * ``"dc"``: the static ``H_m(0)^-1 H_um(0)`` (no extra states, no minimum-phase
          requirement); cancels the unmatched effect on ``y`` only at low frequency.
        * ``"none"``: the term is dropped; the unmatched uncertainty is not compensated.
    n_grid : int
        Grid size of the filter check over ``omega_range`` (endpoints included).

    Attributes
    ----------
    K_g : (m, m) ndarray
        ``-(C A_m^-1 B_m)^-1``.
    B : (n, n) ndarray
        ``[B_m B_um]``.
    filter_check : FilterCheck
        Result of :func:`check_filter_requirements`.
    compensator : StateSpace or None
        Realisation of ``K D (I + omega_0 K D)^-1 H_m^-1 H_um`` for ``"dynamic"``.
    zeros : ndarray
        Transmission zeros of ``H_m`` (checked for ``"dynamic"``).
    """

    A_m: np.ndarray
    B_m: np.ndarray
    C: np.ndarray
    K: np.ndarray
    T_s: float
    omega_0: float = 1.0
    omega_range: tuple[float, float] | None = None
    B_um: np.ndarray | None = None
    D: StateSpace | None = None
    unmatched: str = "dynamic"
    n_grid: int = 101
    K_g: np.ndarray = field(init=False, repr=False)
    B: np.ndarray = field(init=False, repr=False)
    filter_check: FilterCheck = field(init=False, repr=False)
    compensator: StateSpace | None = field(init=False, repr=False)
    zeros: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        A_m = as_square("A_m", self.A_m)
        n = A_m.shape[0]
        check_hurwitz("A_m", A_m)
        B_m = as_array(
            "B_m", np.reshape(self.B_m, (n, -1)) if np.size(self.B_m) % n == 0 else self.B_m, ndim=2
        )
        if B_m.shape[0] != n or B_m.shape[1] > n:
            raise ShapeError(describe("B_m", f"shape ({n}, m) with m <= {n}", f"shape {B_m.shape}"))
        m = B_m.shape[1]
        if np.linalg.matrix_rank(B_m) < m:
            raise ValidationError(describe("B_m", "full column rank", B_m.tolist()))
        C = as_array(
            "C", np.reshape(self.C, (-1, n)) if np.size(self.C) % n == 0 else self.C, shape=(m, n)
        )
        K = _gain("K", self.K, m)
        T_s = positive("T_s", self.T_s)
        w0 = positive("omega_0", self.omega_0)
        rng = (w0, w0) if self.omega_range is None else _omega_range(self.omega_range)
        if not rng[0] <= w0 <= rng[1]:
            raise ValidationError(describe("omega_0", f"a value in omega_range {list(rng)}", w0))
        if self.unmatched not in UNMATCHED_OPTIONS:
            raise ValidationError(
                describe("unmatched", f"one of {list(UNMATCHED_OPTIONS)}", self.unmatched)
            )
        if self.B_um is None:
            B_um = unmatched_basis(B_m)
            B_um.setflags(write=False)
        else:
            B_um = as_array(
                "B_um",
                np.reshape(self.B_um, (n, -1)) if np.size(self.B_um) else np.zeros((n, 0)),
                shape=(n, n - m),
            )
            orth = np.abs(B_m.T @ B_um).max() if B_um.size else 0.0
            if orth > 1e-10 * max(1.0, np.abs(B_m).max() * np.abs(B_um).max()):
                raise ValidationError(
                    describe("B_um", "B_m^T B_um = 0", f"max |B_m^T B_um| = {orth:.3g}")
                )
        B = np.hstack([B_m, B_um])
        check_nonsingular("B", B)
        H0 = C @ np.linalg.solve(A_m, B_m)
        try:
            check_nonsingular("C", H0)
        except ValidationError:
            raise ValidationError(
                describe(
                    "C", "C A_m^-1 B_m nonsingular (K_g = -(C A_m^-1 B_m)^-1 exists)", H0.tolist()
                )
            ) from None
        K_g = -np.linalg.inv(H0)
        Dsys = _integrator(m) if self.D is None else as_state_space(self.D, name="D")
        if (Dsys.n_inputs, Dsys.n_outputs) != (m, m):
            raise ShapeError(
                describe("D", f"a {m}x{m} system", f"{Dsys.n_outputs}x{Dsys.n_inputs}")
            )
        chk = check_filter_requirements(K, Dsys, rng, n_grid=self.n_grid)
        zeros = transmission_zeros(A_m, B_m, C)
        comp = None
        if self.unmatched == "dynamic" and n > m:
            if np.any(zeros.real >= 0):
                raise ValidationError(
                    describe(
                        "C",
                        "H_m(s) = C (sI - A_m)^-1 B_m minimum-phase for unmatched='dynamic'",
                        f"transmission zeros {np.round(zeros, 6).tolist()}",
                        hint="use unmatched='dc' or 'none'",
                    )
                )
            comp = _unmatched_compensator(A_m, B_m, B_um, C, self._filter(K, Dsys, w0))
            if comp.n_states and not comp.is_stable():
                raise ValidationError(
                    describe(
                        "C",
                        "a stable unmatched compensator (H_m minimum-phase)",
                        f"poles {np.round(comp.poles(), 6).tolist()}",
                    )
                )
        for key, val in (
            ("A_m", A_m),
            ("B_m", B_m),
            ("C", C),
            ("K", K),
            ("T_s", T_s),
            ("omega_0", w0),
            ("omega_range", rng),
            ("B_um", B_um),
            ("D", Dsys),
            ("K_g", K_g),
            ("B", B),
            ("filter_check", chk),
            ("compensator", comp),
            ("zeros", zeros),
        ):
            object.__setattr__(self, key, val)

    @staticmethod
    def _filter(K, D, w0) -> StateSpace:
        """``F(s) = K D (I + omega_0 K D)^-1``, the map ``v -> -u`` of the control law."""
        A = D.A - w0 * D.B @ K @ D.C
        return StateSpace(A, D.B, K @ D.C)

    # -- sizes -------------------------------------------------------------------------
    @property
    def n_outputs(self) -> int:
        """Measured outputs: the whole state."""
        return self.A_m.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B_m.shape[1]

    n_ref = n_inputs

    def layout(self) -> BoundLayout:
        """The parameter and state layout of this design (:data:`LAYOUT`, bound to its sizes)."""
        n, m = self.B_m.shape
        return LAYOUT.bind(
            n=n,
            m=m,
            q=n - m,
            nd=self.D.n_states,
            n2=0 if self.compensator is None else self.compensator.n_states,
        )

    @property
    def n_state(self) -> int:
        return self.layout().n_state

    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        """Recorded controller signals: name -> (start, stop, dimension)."""
        return self.layout().state_layout()

    def filter_system(self, omega: float | None = None) -> StateSpace:
        """``C(s) = omega K D (I + omega K D)^-1`` (at ``omega_0`` by default)."""
        w = self.omega_0 if omega is None else positive("omega", omega)
        return _closed_filter(self.K, self.D, w)

    # -- compiled form -----------------------------------------------------------------
    def kernels(self) -> dict[str, Kernel]:
        """The kernels, specialised to this controller's sizes."""
        return self.layout().kernels(sf_init, sf_sample, sf_control, sf_advance)

    def sample_steps(self, h: float) -> int:
        """``T_s / h``, refusing a ``T_s`` that is not an integer multiple of ``h``."""
        return steps_per("T_s", self.T_s, h)

    def adaptation_gain(self) -> np.ndarray:
        """``-B^-1 Phi(T_s)^-1 e^(A_m T_s)``, the matrix of the piecewise-constant law."""
        M = phi_inverse(self.A_m, self.T_s) @ scipy.linalg.expm(self.A_m * self.T_s)
        return -np.linalg.solve(self.B, M)

    def pack(self, h: float) -> np.ndarray:
        """Parameter vector of the kernels for the integration step ``h``."""
        self.sample_steps(h)
        lay = self.layout()
        m, q = lay.sizes["m"], lay.sizes["q"]
        Ad, Ph = zoh_matrices(self.A_m, self.B, h)
        F = self._filter(self.K, self.D, self.omega_0)
        Fa, Fb = zoh_matrices(F.A, F.B, h)
        G0 = np.zeros((m, q))
        if self.unmatched == "dc" and q:
            Hu0 = self.C @ np.linalg.solve(self.A_m, self.B_um)
            G0 = -self.K_g @ Hu0  # H_m(0)^-1 H_um(0), H_m(0) = -C A_m^-1 B_m = K_g^-1
        if self.compensator is not None:
            Za, Zb = zoh_matrices(self.compensator.A, self.compensator.B, h)
            Zc, Zd = -self.compensator.C, -self.compensator.D
        else:
            Za, Zb, Zc, Zd = np.zeros((0, 0)), np.zeros((0, q)), np.zeros((m, 0)), np.zeros((m, q))
        return lay.pack(
            w0=self.omega_0,
            ad=Ad,
            pm=Ph[:, :m],
            pu=Ph[:, m:],
            ks=self.adaptation_gain(),
            cu=-F.C,
            fa=Fa,
            fb=Fb,
            g0=G0,
            kg=self.K_g,
            c=self.C,
            za=Za,
            zb=Zb,
            zc=Zc,
            zd=Zd,
        )


# --------------------------------------------------------------------------- projection law

_project_nb = njit(project)

#: Parameters and state of :class:`L1ProjectionStateFeedback`.
PROJECTION_LAYOUT = Layout(
    name="projection L1",
    sizes=("n", "nd"),
    params=(
        ("w_c", ()),  # centre of omega_range
        ("h", ()),
        ("gamma", ()),
        ("k_g", ()),
        ("theta_bound", 2),  # [theta_max, epsilon] of each projection
        ("sigma_bound", 2),
        ("omega_bound", 2),
        ("ad", ("n", "n")),  # e^(A_m h)
        ("pb", "n"),  # Gamma(h) b
        ("pbv", "n"),  # P b
        ("fa", ("nd", "nd")),  # filter closed at omega_c, discretised
        ("fb", "nd"),
        ("cu", "nd"),  # -k C_D
        ("c", "n"),
    ),
    state=(
        ("xhat", "n", "state"),
        ("theta_hat", "n", "state"),
        ("sigma_hat", 1, "input"),
        ("omega_hat", 1, "input"),
        ("xi", "nd"),
        ("x_des", "n", "state"),
        ("y_des", 1, "reference"),
        ("work", "3 * n + nd + 2"),
    ),
)


def pj_init(t, y, ref, pc, cs):
    """``xhat(0) = x(0)``, ``theta_hat = 0``, ``sigma_hat = 0``, ``omega_hat = omega_c``."""
    n, o_w_c, s_xhat, s_omega_hat, s_x_des = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(n):
        cs[s_xhat + i] = y[i]
        cs[s_x_des + i] = y[i]
    cs[s_omega_hat] = pc[o_w_c]


def pj_sample(t, y, ref, pc, cs):
    """No sampled update: the projection law is continuous (integrated in advance)."""
    return


def pj_control(t, y, ref, pc, cs, u):
    """``u = -k C_D xi`` (filter output), ``y_des = c^T x_des``."""
    n, nd, o_cu, o_c, s_xi, s_x_des, s_y_des = layout_constants()
    s = 0.0
    for j in range(nd):
        s += pc[o_cu + j] * cs[s_xi + j]
    u[0] = s
    c = 0.0
    for j in range(n):
        c += pc[o_c + j] * cs[s_x_des + j]
    cs[s_y_des] = c


def pj_advance(t, y, ref, u, pc, cs):
    """Euler step of the laws, exact ZOH step of predictor, filter and desired system."""
    n, nd, o_w_c, o_h, o_gamma, o_k_g, o_ad, o_pb, o_pbv, o_fa, o_fb = layout_constants()
    o_theta_bound, o_sigma_bound, o_omega_bound = layout_constants()
    s_xhat, s_theta_hat, s_sigma_hat, s_omega_hat, s_xi, s_x_des, s_work = layout_constants()
    h = pc[o_h]
    gam = pc[o_gamma]
    k_g = pc[o_k_g]
    w_c = pc[o_w_c]
    x = s_xhat
    th = s_theta_hat
    sg = s_sigma_hat
    om = s_omega_hat
    e = s_xi
    d = s_x_des
    w = s_work
    # xtilde^T P b and the held predictor input eta = omega u + theta^T x + sigma
    s = 0.0
    for i in range(n):
        s += (cs[x + i] - y[i]) * pc[o_pbv + i]
    eta = cs[om] * u[0] + cs[sg]
    for i in range(n):
        eta += cs[th + i] * y[i]
    # predictor and desired system (exact, inputs held)
    for i in range(n):
        a = pc[o_pb + i] * eta
        b = pc[o_pb + i] * k_g * ref[0]
        for j in range(n):
            a += pc[o_ad + i * n + j] * cs[x + j]
            b += pc[o_ad + i * n + j] * cs[d + j]
        cs[w + i] = a
        cs[w + n + i] = b
    # filter: xi' = (A_D - omega_c k B_D C_D) xi + B_D ((omega_hat - omega_c) u + theta^T x
    #              + sigma - k_g r)
    v = eta - w_c * u[0] - k_g * ref[0]
    for i in range(nd):
        acc = pc[o_fb + i] * v
        for j in range(nd):
            acc += pc[o_fa + i * nd + j] * cs[e + j]
        cs[w + 2 * n + i] = acc
    # laws (Euler): theta' = G Proj(theta, -x s), sigma' = G Proj(sigma, -s),
    #               omega' = G Proj(omega - omega_c, -u s)
    for i in range(n):
        cs[w + 2 * n + nd + i] = -y[i] * s
    _project_nb(
        cs[th : th + n],
        cs[w + 2 * n + nd : w + 3 * n + nd],
        pc[o_theta_bound : o_theta_bound + 2],
        cs[w + 2 * n + nd : w + 3 * n + nd],
    )
    for i in range(n):
        cs[th + i] += h * gam * cs[w + 2 * n + nd + i]
    o = w + 3 * n + nd
    cs[o] = -s
    _project_nb(
        cs[sg : sg + 1], cs[o : o + 1], pc[o_sigma_bound : o_sigma_bound + 2], cs[o : o + 1]
    )
    cs[sg] += h * gam * cs[o]
    cs[o + 1] = cs[om] - w_c
    cs[o] = -u[0] * s
    _project_nb(
        cs[o + 1 : o + 2], cs[o : o + 1], pc[o_omega_bound : o_omega_bound + 2], cs[o : o + 1]
    )
    cs[om] += h * gam * cs[o]
    for i in range(n):
        cs[x + i] = cs[w + i]
        cs[d + i] = cs[w + n + i]
    for i in range(nd):
        cs[e + i] = cs[w + 2 * n + i]


@dataclass(frozen=True, eq=False)
class L1ProjectionStateFeedback:
    """SISO L1 state feedback with the projection-based law (Cao and Hovakimyan, 2008).

    Plant ``x' = A_m x + b (omega u + theta^T x + sigma(t))``, whole state measured;
    predictor ``xhat' = A_m xhat + b (omega_hat u + theta_hat^T x + sigma_hat)``,
    ``xhat(0) = x(0)``; laws, with ``xtilde = xhat - x`` and ``A_m^T P + P A_m = -Q``:

    .. math::

        \\dot{\\hat\\theta} = \\Gamma\\,\\mathrm{Proj}(\\hat\\theta, -x\\,\\tilde x^T P b),\\quad
        \\dot{\\hat\\sigma} = \\Gamma\\,\\mathrm{Proj}(\\hat\\sigma, -\\tilde x^T P b),\\quad
        \\dot{\\hat\\omega} = \\Gamma\\,\\mathrm{Proj}(\\hat\\omega, -u\\,\\tilde x^T P b);

    control ``u(s) = -k D(s) (eta_hat(s) - k_g r(s))``,
    ``eta_hat = omega_hat u + theta_hat^T x + sigma_hat``, ``k_g = -1/(c^T A_m^-1 b)``.

    Discretisation (stated): the laws are integrated by forward Euler over each step
    ``h`` from the values at the step's start (the controller sees ``x`` only there);
    the predictor, the desired system and the filter advance exactly with their inputs
    held.  The filter is closed exactly at the centre ``omega_c`` of ``omega_range``:
    ``xi' = (A_D - omega_c k B_D C_D) xi + B_D ((omega_hat - omega_c) u + theta_hat^T x +
    sigma_hat - k_g r)``, ``u = -k C_D xi``.  ``omega_hat`` is kept in
    ``[lo, hi]`` by projecting ``omega_hat - omega_c`` onto the ball of radius
    ``(hi - lo)/2``.  The projection operator is
    :func:`l1coord.l1.projection.project` (its bound functions ``f``).

    Parameters
    ----------
    A_m : (n, n) array_like
        Hurwitz.
    b : (n,) array_like
    c : (n,) array_like
        Performance output ``y = c^T x``; ``c^T A_m^-1 b != 0``.
    k : float
        Filter gain.
    Gamma : float
        Adaptation rate (the same for the three laws, as in the source).
    theta_bound, sigma_bound : ProjectionBound
        Projection bounds of ``theta_hat`` (``|theta_hat| <= theta_max``) and
        ``sigma_hat``.
    omega_range : (float, float)
        Known range of ``omega`` (``0 < lo < hi``).
    omega_epsilon : float
        Boundary-layer width of the projection of ``omega_hat``.
    Q : (n, n) array_like, optional
        Symmetric positive definite; identity by default.
    D : LTI system, optional
        SISO strictly proper ``D(s)``, ``1/s`` by default.
    T_s : float
        Period at which the engine calls the (empty) sample kernel; the integration step
        used when :func:`l1coord.sim.simulate` is called without ``h``.
    """

    A_m: np.ndarray
    b: np.ndarray
    c: np.ndarray
    k: float
    Gamma: float
    theta_bound: ProjectionBound
    sigma_bound: ProjectionBound
    omega_range: tuple[float, float]
    omega_epsilon: float = 0.1
    Q: np.ndarray | None = None
    D: StateSpace | None = None
    T_s: float = 1e-4
    n_grid: int = 101
    P: np.ndarray = field(init=False, repr=False)
    k_g: float = field(init=False, repr=False)

    def __post_init__(self):
        A_m = as_square("A_m", self.A_m)
        n = A_m.shape[0]
        check_hurwitz("A_m", A_m)
        b = as_vector("b", np.ravel(self.b), n)
        c = as_vector("c", np.ravel(self.c), n)
        k = positive("k", self.k)
        gam = positive("Gamma", self.Gamma)
        for name in ("theta_bound", "sigma_bound"):
            if not isinstance(getattr(self, name), ProjectionBound):
                raise ParameterTypeError(
                    describe(name, "a ProjectionBound", type(getattr(self, name)).__name__)
                )
        lo, hi = _omega_range(self.omega_range)
        if not lo < hi:
            raise ValidationError(describe("omega_range", "lo < hi", self.omega_range))
        positive("omega_epsilon", self.omega_epsilon)
        Q = np.eye(n) if self.Q is None else as_square("Q", self.Q, n)
        if not np.allclose(Q, Q.T) or np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] <= 0:
            raise ValidationError(describe("Q", "a symmetric positive definite matrix", Q.tolist()))
        Dsys = _integrator(1) if self.D is None else as_state_space(self.D, name="D")
        check_filter_requirements(np.array([[k]]), Dsys, (lo, hi), n_grid=self.n_grid)
        dc = float(c @ np.linalg.solve(A_m, b))
        if abs(dc) < 1e-12 * max(1.0, np.abs(c).max() * np.abs(b).max()):
            raise ValidationError(describe("c", "c^T A_m^-1 b != 0 (k_g exists)", dc))
        P = scipy.linalg.solve_continuous_lyapunov(A_m.T, -Q)
        P = 0.5 * (P + P.T)
        T_s = positive("T_s", self.T_s)
        for key, val in (
            ("A_m", A_m),
            ("b", b),
            ("c", c),
            ("k", k),
            ("Gamma", gam),
            ("omega_range", (lo, hi)),
            ("Q", Q),
            ("D", Dsys),
            ("T_s", T_s),
            ("P", P),
            ("k_g", -1.0 / dc),
        ):
            object.__setattr__(self, key, val)

    n_inputs = 1
    n_ref = 1

    @property
    def n_outputs(self) -> int:
        return self.A_m.shape[0]

    def layout(self) -> BoundLayout:
        """The parameter and state layout (:data:`PROJECTION_LAYOUT`, bound to its sizes)."""
        return PROJECTION_LAYOUT.bind(n=self.A_m.shape[0], nd=self.D.n_states)

    @property
    def n_state(self) -> int:
        return self.layout().n_state

    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        return self.layout().state_layout()

    def kernels(self) -> dict[str, Kernel]:
        return {
            **self.layout().kernels(pj_init, pj_sample, pj_control, pj_advance),
            "_project_nb": Kernel(project, role="projection operator"),
        }

    def sample_steps(self, h: float) -> int:
        return steps_per("T_s", self.T_s, h)

    def pack(self, h: float) -> np.ndarray:
        self.sample_steps(h)
        lo, hi = self.omega_range
        w_c = 0.5 * (lo + hi)
        Ad, Pb = zoh_matrices(self.A_m, self.b[:, None], h)
        Dd = self.D
        Fa, Fb = zoh_matrices(Dd.A - w_c * self.k * Dd.B @ Dd.C, Dd.B, h)
        return self.layout().pack(
            w_c=w_c,
            h=h,
            gamma=self.Gamma,
            k_g=self.k_g,
            theta_bound=[self.theta_bound.theta_max, self.theta_bound.epsilon],
            sigma_bound=[self.sigma_bound.theta_max, self.sigma_bound.epsilon],
            omega_bound=[0.5 * (hi - lo), self.omega_epsilon],
            ad=Ad,
            pb=Pb[:, 0],
            pbv=self.P @ self.b,
            fa=Fa,
            fb=Fb[:, 0],
            cu=-self.k * Dd.C[0],
            c=self.c,
        )
