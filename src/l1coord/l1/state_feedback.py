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

* :class:`L1ProjectionStateFeedback` (:mod:`l1coord.l1.projection_state_feedback`) --
  the projection-based law of C. Cao and N. Hovakimyan, IEEE TAC 53(2), 2008, for the
  SISO matched plant ``x' = A_m x + b (omega u + theta^T x + sigma)``.

Hybrid timing (docs/kernels.md): the control is held over each integration step ``h``;
the predictor, the filter, the unmatched compensator and the desired system advance by
their exact zero-order-hold matrices; the piecewise-constant law runs every ``T_s``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .._validate import as_array, as_square, check_hurwitz, check_nonsingular, positive, steps_per
from ..errors import ShapeError, ValidationError, describe
from ..lti import StateSpace, as_state_space, zoh_matrices
from ..polymatrix import adjugate, transfer_numerators, transmission_zeros, trim
from ..polymatrix import det as poly_det
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants
from .filter_check import (
    FilterCheck,
    check_filter_requirements,
    closed_filter,
    gain_matrix,
    integrator,
    omega_interval,
)
from .phi import phi_inverse
from .projection_state_feedback import L1ProjectionStateFeedback

__all__ = [
    "FilterCheck",
    "L1StateFeedback",
    "L1ProjectionStateFeedback",
    "LAYOUT",
    "check_filter_requirements",
    "transmission_zeros",
    "unmatched_basis",
    "UNMATCHED_OPTIONS",
]

#: Options of the unmatched compensation ``H_m^-1(s) H_um(s) sigma2_hat``.
UNMATCHED_OPTIONS = ("dynamic", "dc", "none")


def unmatched_basis(B_m) -> np.ndarray:
    """Orthonormal basis ``B_um`` of the null space of ``B_m^T`` (``B_m^T B_um = 0``).

    Computed with :func:`scipy.linalg.null_space`; shape ``(n, n - m)`` for a full
    column rank ``B_m`` of shape ``(n, m)``.
    """
    B_m = as_array("B_m", np.atleast_2d(B_m), ndim=2)
    return scipy.linalg.null_space(B_m.T)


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
    Nm, _ = transfer_numerators(A_m, B_m, C)
    Nu, _ = transfer_numerators(A_m, B_um, C)
    Fn, phi = transfer_numerators(filt.A, filt.B, filt.C)
    scale = max(float(np.max(np.abs(np.concatenate([p for row in Nm for p in row])))), 1e-300)
    Nm = [[trim(p, scale) for p in row] for row in Nm]
    det = trim(poly_det(Nm), max(float(np.abs(poly_det(Nm)).max()), 1e-300))
    if np.all(det == 0):
        raise ValidationError(
            describe(
                "C",
                "H_m(s) = C (sI - A_m)^-1 B_m invertible (not identically singular)",
                "det H_m(s) = 0",
            )
        )
    adj = adjugate(Nm)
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
        rows = [trim(r, sc) for r in rows]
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
        import scipy.signal  # slow to import: loaded on first use

        with warnings.catch_warnings():  # leading zeros are expected, see trim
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
class L1StateFeedback(LayoutController):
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
        K = gain_matrix("K", self.K, m)
        T_s = positive("T_s", self.T_s)
        w0 = positive("omega_0", self.omega_0)
        rng = (w0, w0) if self.omega_range is None else omega_interval(self.omega_range)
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
        Dsys = integrator(m) if self.D is None else as_state_space(self.D, name="D")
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
            dict(
                n=n,
                m=m,
                q=n - m,
                nd=self.D.n_states,
                n2=0 if self.compensator is None else self.compensator.n_states,
            )
        )

    def filter_system(self, omega: float | None = None) -> StateSpace:
        """``C(s) = omega K D (I + omega K D)^-1`` (at ``omega_0`` by default)."""
        w = self.omega_0 if omega is None else positive("omega", omega)
        return closed_filter(self.K, self.D, w)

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
            dict(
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
        )
