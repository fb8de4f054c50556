"""Model-reference adaptive control baselines.

* :class:`MRACController` -- Lyapunov MRAC for plants affine in ``u`` with a known
  regressor (E. Lavretsky and K. A. Wise, *Robust and Adaptive Control*, Springer 2013,
  chapter 9), whole state measured;
* :class:`MRACVelocityController` -- per-axis MRAC of an agent's velocity for a
  trajectory reference (P. Ioannou and J. Sun, *Robust Adaptive Control*, 1996,
  section 6.3), the law of :class:`l1coord.framework.MRACTracker`.

See :mod:`l1coord.l1.baselines`.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

from .._validate import (
    as_array,
    as_square,
    as_vector,
    check_hurwitz,
    finite_float,
    positive,
    positive_int,
    steps_per,
)
from ..errors import ParameterTypeError, ValidationError, describe
from ..lti import zoh_matrices
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants
from .nominal import rows_matrix
from .projection import ProjectionBound, project

__all__ = [
    "AXIS_MRAC_LAYOUT",
    "MRAC_LAYOUT",
    "MRACController",
    "MRACVelocityController",
    "N_REGRESSORS",
]


# cs: x_ref (n), KrT (m nr), ThT (m N), y_des (nz), e (n), s (m), phi (N), scratch (n + N)

_project_nb = njit(project)


#: Parameters and state of :class:`MRACController`.
MRAC_LAYOUT = Layout(
    name="MRAC",
    sizes=("n", "m", "nr", "nphi", "npp", "proj"),
    params=(
        ("h", ()),
        ("gamma", ()),
        ("gamma_r", ()),
        ("bound", 2),  # projection bound [theta_max, epsilon] (unused without projection)
        ("ad", ("n", "n")),  # reference model, discretised
        ("pg", ("n", "nr")),
        ("pb", ("m", "n")),  # (P B)^T
        ("c", ("m", "n")),
        ("pp", "npp"),  # parameters of phi
        ("kr", ("m", "nr")),  # K_r_hat(0)^T
        ("th", ("m", "nphi")),  # Theta_hat(0)^T
    ),
    state=(
        ("x_des", "n", "state"),
        ("K_r_hat", "m * nr", "gain"),
        ("theta_hat", "m * nphi", "regressor"),
        ("y_des", "m", "reference"),
        ("e", "n"),
        ("s", "m"),
        ("phi", "nphi"),
        ("work", "n + nphi"),
    ),
)


def mrac_init(t, y, ref, pc, cs):
    """``x_ref(0) = x(0)``, ``K_r_hat(0)``, ``Theta_hat(0)`` from the parameters."""
    n, m, nr, nphi, o_kr, o_th, s_x_des, s_K_r_hat, s_theta_hat = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(n):
        cs[s_x_des + i] = y[i]
    for i in range(m * nr):
        cs[s_K_r_hat + i] = pc[o_kr + i]
    for i in range(m * nphi):
        cs[s_theta_hat + i] = pc[o_th + i]


def mrac_sample(t, y, ref, pc, cs):
    """No sampled update (the laws are continuous)."""
    return


def mrac_control(t, y, ref, pc, cs, u):
    """``u = K_r_hat^T r - Theta_hat^T phi(t, x)``; ``y_des = C x_ref``."""
    n, m, nr, nphi, npp, o_c, o_pp, s_x_des, s_K_r_hat, s_theta_hat, s_y_des, s_phi = (
        layout_constants()
    )
    ok = s_K_r_hat
    ot = s_theta_hat
    oy = s_y_des
    of = s_phi
    # ctrl_phi: the regressor kernel, a declared alias of this kernel (Kernel.uses)
    ctrl_phi(t, y, pc[o_pp : o_pp + npp], cs[of : of + nphi])  # noqa: F821
    for j in range(m):
        s = 0.0
        for i in range(nr):
            s += cs[ok + j * nr + i] * ref[i]
        for a in range(nphi):
            s -= cs[ot + j * nphi + a] * cs[of + a]
        u[j] = s
        c = 0.0
        for i in range(n):
            c += pc[o_c + j * n + i] * cs[s_x_des + i]
        cs[oy + j] = c


def mrac_advance(t, y, ref, u, pc, cs):
    """Euler step of the laws from the step's start; exact step of the reference model."""
    n, m, nr, nphi, npp, proj, o_h, o_gamma, o_gamma_r, o_bound, o_ad, o_pg, o_pb, o_pp = (
        layout_constants()
    )
    s_x_des, s_K_r_hat, s_theta_hat, s_e, s_s, s_phi, s_work = layout_constants()
    h = pc[o_h]
    gam = pc[o_gamma]
    gam_r = pc[o_gamma_r]
    x = s_x_des
    ok = s_K_r_hat
    ot = s_theta_hat
    oe = s_e
    os_ = s_s
    of = s_phi
    ow = s_work
    # ctrl_phi: the regressor kernel, a declared alias of this kernel (Kernel.uses)
    ctrl_phi(t, y, pc[o_pp : o_pp + npp], cs[of : of + nphi])  # noqa: F821
    for i in range(n):
        cs[oe + i] = y[i] - cs[x + i]
    for j in range(m):
        s = 0.0
        for i in range(n):
            s += pc[o_pb + j * n + i] * cs[oe + i]
        cs[os_ + j] = s
    # K_r_hat^T' = -Gamma_r s r^T
    for j in range(m):
        for i in range(nr):
            cs[ok + j * nr + i] -= h * gam_r * cs[os_ + j] * ref[i]
    # Theta_hat^T' (row j) = Gamma Proj(Theta_hat[:, j], phi s_j)
    for j in range(m):
        for a in range(nphi):
            cs[ow + n + a] = cs[of + a] * cs[os_ + j]
        if proj == 1:
            _project_nb(
                cs[ot + j * nphi : ot + (j + 1) * nphi],
                cs[ow + n : ow + n + nphi],
                pc[o_bound : o_bound + 2],
                cs[ow + n : ow + n + nphi],
            )
        for a in range(nphi):
            cs[ot + j * nphi + a] += h * gam * cs[ow + n + a]
    # reference model x_ref+ = Ad x_ref + Pg r
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += pc[o_ad + i * n + j] * cs[x + j]
        for j in range(nr):
            s += pc[o_pg + i * nr + j] * ref[j]
        cs[ow + i] = s
    for i in range(n):
        cs[x + i] = cs[ow + i]


def _phi_arity(func: Callable) -> int:
    try:
        sig = inspect.signature(getattr(func, "py_func", func))
    except (TypeError, ValueError):
        raise ParameterTypeError(
            describe("phi", "a Python function phi(t, x, p, out)", func)
        ) from None
    return len(sig.parameters)


@dataclass(frozen=True, eq=False)
class MRACController(LayoutController):
    """Lyapunov MRAC for plants affine in ``u`` (Lavretsky and Wise 2013, chapter 9).

    Plant (unknown ``Lambda``, ``Theta``; whole state measured):
    ``x' = A_m x + B Lambda (u + Theta^T phi(t, x))`` with ``Lambda`` diagonal positive
    (sign known), ``Theta`` in R^(N x m) and a known regressor ``phi`` (append a constant
    1 for a constant disturbance ``d``).  Reference model
    ``x_ref' = A_m x_ref + B K_g r``, ``K_g = -(C A_m^-1 B)^-1`` (as the L1 desired
    system).  With ``e = x - x_ref`` and ``A_m^T P + P A_m = -Q``:

    .. math::

        u = \\hat K_r^T r - \\hat\\Theta^T\\phi(t, x),\\qquad
        \\dot{\\hat\\Theta} = \\Gamma\\,\\phi(t, x)\\,e^T P B,\\qquad
        \\dot{\\hat K}_r = -\\Gamma_r\\, r\\, e^T P B .

    With constant ``Theta`` and ``Lambda`` the Lyapunov function
    ``V = e^T P e + tr(Theta_tilde^T Gamma^-1 Theta_tilde Lambda) +
    tr(K_r_tilde^T Gamma_r^-1 K_r_tilde Lambda)`` (``Theta_tilde = Theta_hat - Theta``,
    ``K_r_tilde = K_r_hat - K_r``, ``Lambda K_r^T = K_g``) has ``V' = -e^T Q e <= 0``, so
    ``e`` is bounded and, by Barbalat's lemma, ``e -> 0``
    (:meth:`lyapunov_function`).  With ``projection`` each column of ``Theta_hat`` is
    updated by ``Gamma Proj(Theta_hat_j, phi (e^T P B)_j)`` (:mod:`l1coord.l1.projection`).

    Discretisation (stated): forward Euler over each step ``h`` from the values at the
    step's start (the controller sees ``x`` only there); the reference model advances
    exactly with ``r`` held.

    Not defined for non-affine plants (the chapter-2 plant), which have no regressor form.

    Parameters
    ----------
    A_m : (n, n) array_like
        Hurwitz.
    B : (n, m) array_like
        Input matrix (the ``B_m`` of the L1 design).
    C : (m, n) array_like
        Performance output, for ``K_g``.
    phi : callable
        Regressor kernel ``phi(t, x, p, out)`` writing ``N`` values into ``out``;
        compiled with the loop (plain Python/NumPy, no allocation).
    n_phi : int
        ``N``.
    Gamma : float
        Adaptation rate of ``Theta_hat``.
    phi_params : array_like, optional
        Parameter vector ``p`` of ``phi``.
    Gamma_r : float, optional
        Adaptation rate of ``K_r_hat`` (``>= 0``; ``0`` keeps ``K_r_hat = K_g``, for a
        known ``Lambda = I``); ``Gamma`` by default.
    Q : (n, n) array_like, optional
        Symmetric positive definite, identity by default.
    projection : ProjectionBound, optional
        Keeps every column of ``Theta_hat`` in ``|theta| <= theta_max``.
    theta_0 : (N, m) array_like, optional
        Initial ``Theta_hat`` (zero by default).
    T_s : float
        Period of the (empty) sample kernel; the default integration step.
    """

    A_m: np.ndarray
    B: np.ndarray
    C: np.ndarray
    phi: Callable
    n_phi: int
    Gamma: float
    phi_params: np.ndarray | None = None
    Gamma_r: float | None = None
    Q: np.ndarray | None = None
    projection: ProjectionBound | None = None
    theta_0: np.ndarray | None = None
    T_s: float = 1e-3
    P: np.ndarray = field(init=False, repr=False)
    K_g: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        A_m = as_square("A_m", self.A_m)
        n = A_m.shape[0]
        check_hurwitz("A_m", A_m)
        B = rows_matrix("B", self.B, n)
        m = B.shape[1]
        if np.linalg.matrix_rank(B) < m:
            raise ValidationError(describe("B", "full column rank", B.tolist()))
        C = as_array(
            "C", np.reshape(self.C, (-1, n)) if np.size(self.C) % n == 0 else self.C, shape=(m, n)
        )
        H0 = C @ np.linalg.solve(A_m, B)
        if np.linalg.matrix_rank(H0) < m:
            raise ValidationError(describe("C", "C A_m^-1 B nonsingular", H0.tolist()))
        if not callable(self.phi) or _phi_arity(self.phi) != 4:
            raise ParameterTypeError(describe("phi", "a function phi(t, x, p, out)", self.phi))
        N = positive_int("n_phi", self.n_phi)
        gam = positive("Gamma", self.Gamma)
        gam_r = gam if self.Gamma_r is None else finite_float("Gamma_r", self.Gamma_r)
        if gam_r < 0:
            raise ValidationError(describe("Gamma_r", "a non-negative number", self.Gamma_r))
        pp = np.zeros(0) if self.phi_params is None else as_vector("phi_params", self.phi_params)
        Q = np.eye(n) if self.Q is None else as_square("Q", self.Q, n)
        if not np.allclose(Q, Q.T) or np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] <= 0:
            raise ValidationError(describe("Q", "a symmetric positive definite matrix", Q.tolist()))
        if self.projection is not None and not isinstance(self.projection, ProjectionBound):
            raise ParameterTypeError(
                describe("projection", "a ProjectionBound or None", self.projection)
            )
        th0 = (
            np.zeros((N, m))
            if self.theta_0 is None
            else as_array(
                "theta_0",
                np.reshape(self.theta_0, (N, -1))
                if np.size(self.theta_0) == N * m
                else self.theta_0,
                shape=(N, m),
            )
        )
        P = scipy.linalg.solve_continuous_lyapunov(A_m.T, -Q)
        for key, val in (
            ("A_m", A_m),
            ("B", B),
            ("C", C),
            ("n_phi", N),
            ("Gamma", gam),
            ("Gamma_r", gam_r),
            ("phi_params", pp),
            ("Q", Q),
            ("theta_0", th0),
            ("T_s", positive("T_s", self.T_s)),
            ("P", 0.5 * (P + P.T)),
            ("K_g", -np.linalg.inv(H0)),
        ):
            object.__setattr__(self, key, val)

    @property
    def n_outputs(self) -> int:
        return self.A_m.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    n_ref = n_inputs

    def layout(self) -> BoundLayout:
        """The parameter and state layout of this design (:data:`MRAC_LAYOUT`)."""
        m = self.n_inputs
        return MRAC_LAYOUT.bind(
            dict(
                n=self.n_outputs,
                m=m,
                nr=m,
                nphi=self.n_phi,
                npp=self.phi_params.size,
                proj=0 if self.projection is None else 1,
            )
        )

    def kernels(self) -> dict[str, Kernel]:
        return {
            **self.layout().kernels(
                mrac_init, mrac_sample, mrac_control, mrac_advance, uses=("ctrl_phi",)
            ),
            "ctrl_phi": Kernel(self.phi, role="MRAC regressor"),
            "_project_nb": Kernel(project, role="projection operator"),
        }

    def sample_steps(self, h: float) -> int:
        return steps_per("T_s", self.T_s, h)

    def pack(self, h: float) -> np.ndarray:
        self.sample_steps(h)
        Ad, Pg = zoh_matrices(self.A_m, self.B @ self.K_g, h)
        return self.layout().pack(
            dict(
                h=h,
                gamma=self.Gamma,
                gamma_r=self.Gamma_r,
                bound=np.zeros(2) if self.projection is None else self.projection.pack(),
                ad=Ad,
                pg=Pg,
                pb=(self.P @ self.B).T,
                c=self.C,
                pp=self.phi_params,
                kr=self.K_g.T,
                th=self.theta_0.T,
            )
        )

    def lyapunov_function(self, e, theta_tilde, kr_tilde, Lambda) -> np.ndarray:
        """``V = e^T P e + tr(Th~^T Gamma^-1 Th~ Lambda) + tr(Kr~^T Gamma_r^-1 Kr~ Lambda)``.

        Parameters
        ----------
        e : (T, n) array_like
            Tracking errors ``x - x_ref`` over time.
        theta_tilde : (T, N, m) array_like
            ``Theta_hat - Theta``.
        kr_tilde : (T, m, m) array_like
            ``K_r_hat - K_r`` (omitted from ``V`` when ``Gamma_r = 0``).
        Lambda : (m, m) array_like
            The plant's input gain.
        """
        e = np.asarray(e, float)
        th = np.asarray(theta_tilde, float)
        kr = np.asarray(kr_tilde, float)
        Lam = np.atleast_2d(np.asarray(Lambda, float))
        V = np.einsum("ti,ij,tj->t", e, self.P, e)
        V = V + np.einsum("tam,mk,tak->t", th, Lam, th) / self.Gamma
        if self.Gamma_r > 0:
            V = V + np.einsum("tam,mk,tak->t", kr, Lam, kr) / self.Gamma_r
        return V


# --------------------------------------------------------------------------- per-axis MRAC

#: Size of the MRAC regressor per axis: ``phi = (v |v|, sin(q) cos(v), 1, v)``.
N_REGRESSORS = 4


#: Parameters and state of :class:`MRACVelocityController`.
AXIS_MRAC_LAYOUT = Layout(
    name="per-axis MRAC",
    sizes=("d", "nphi"),
    params=(
        ("a_m", ()),
        ("b", ()),  # b_nom
        ("gx", ()),  # gamma_x
        ("gr", ()),  # gamma_r
        ("kx0", ()),  # k_x(0) = (a_m - a_nom) / b_nom
        ("gt", ()),  # gamma_theta
        ("ead", ()),  # e^(a_m h)
        ("phd", ()),  # (e^(a_m h) - 1) / a_m
        ("h", ()),
    ),
    state=(
        ("v_model", "d", "axis"),
        ("k_x", "d", "axis"),
        ("k_r", "d", "axis"),
        ("theta", "d * nphi"),
        ("u_ad", "d", "axis"),
    ),
)


def axis_mrac_init(t, y, ref, pc, cs):
    """``v_m(0) = v(0)``, ``k_x = k_x0``, ``k_r = 1``, ``theta = 0``."""
    d, o_kx0, s_v_model, s_k_x, s_k_r = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for k in range(d):
        cs[s_v_model + k] = y[k]
        cs[s_k_x + k] = pc[o_kx0]
        cs[s_k_r + k] = 1.0


def axis_mrac_sample(t, y, ref, pc, cs):
    """The MRAC law is continuous: nothing is sampled."""
    return


def axis_mrac_control(t, y, ref, pc, cs, u):
    """``u_k = k_x v_k + k_r rbar_k - theta_k^T phi_k``, ``rbar = (y*' - a_m y*) / b_nom``."""
    d, nphi, o_a_m, o_b, s_k_x, s_k_r, s_theta, s_u_ad = layout_constants()
    a_m = pc[o_a_m]
    b = pc[o_b]
    o_th = s_theta
    for k in range(d):
        v = y[k]
        q = y[d + k]
        rbar = (ref[d + k] - a_m * ref[k]) / b
        o = o_th + nphi * k
        ad = cs[o] * v * abs(v) + cs[o + 1] * math.sin(q) * math.cos(v) + cs[o + 2] + cs[o + 3] * v
        u[k] = cs[s_k_x + k] * v + cs[s_k_r + k] * rbar - ad
        cs[s_u_ad + k] = -ad


def axis_mrac_advance(t, y, ref, u, pc, cs):
    """Reference model ``v_m' = a_m v_m + y*' - a_m y*`` stepped exactly; the laws
    ``k_x' = -gamma_x v e``, ``k_r' = -gamma_r rbar e``, ``theta' = gamma_theta phi e``
    (``e = v - v_m``, sign of the input gain known positive) by one Euler step."""
    d, nphi, o_a_m, o_b, o_gx, o_gr, o_gt, o_ead, o_phd, o_h = layout_constants()
    s_v_model, s_k_x, s_k_r, s_theta = layout_constants()
    a_m = pc[o_a_m]
    b = pc[o_b]
    gx = pc[o_gx]
    gr = pc[o_gr]
    gt = pc[o_gt]
    ead = pc[o_ead]
    phd = pc[o_phd]
    h = pc[o_h]
    vm = s_v_model
    o_th = s_theta
    for k in range(d):
        v = y[k]
        q = y[d + k]
        e = v - cs[vm + k]
        rbar = (ref[d + k] - a_m * ref[k]) / b
        cs[s_k_x + k] -= h * gx * v * e
        cs[s_k_r + k] -= h * gr * rbar * e
        o = o_th + nphi * k
        cs[o] += h * gt * v * abs(v) * e
        cs[o + 1] += h * gt * math.sin(q) * math.cos(v) * e
        cs[o + 2] += h * gt * e
        cs[o + 3] += h * gt * v * e
        cs[vm + k] = ead * cs[vm + k] + phd * (ref[d + k] - a_m * ref[k])


@dataclass(frozen=True, eq=False)
class MRACVelocityController(LayoutController):
    """Per-axis Lyapunov MRAC of an affine agent's velocity, for a trajectory reference.

    The law of :class:`l1coord.framework.MRACTracker` (P. Ioannou and J. Sun, *Robust
    Adaptive Control*, 1996, section 6.3): on each axis ``k`` of an agent with
    measurement ``y = (v, q)`` and reference ``[y*, y*']``, reference model
    ``v_m' = a_m v_m + y*' - a_m y*``, control
    ``u = k_x v + k_r rbar - theta^T phi(q, v)``, ``rbar = (y*' - a_m y*) / b_nom``,
    regressor ``phi = (v|v|, sin(q) cos(v), 1, v)``, laws ``k_x' = -gamma v e``,
    ``k_r' = -gamma rbar e``, ``theta' = gamma phi e`` (``e = v - v_m``, one Euler step
    per ``h``).  Unlike :class:`MRACController` (whole state, ``e^T P B``, a regressor
    kernel of the user) it adapts a feedback gain ``k_x`` and uses the fixed regressor.
    """

    a_m: float
    b_nom: float
    a_nom: float
    gamma: float
    dim: int = 2

    T_s = None  # continuous law

    def __post_init__(self):
        if finite_float("a_m", self.a_m) >= 0:
            raise ValidationError(describe("a_m", "a negative number", self.a_m))
        positive("b_nom", self.b_nom)
        finite_float("a_nom", self.a_nom)
        positive("gamma", self.gamma)

    @property
    def n_inputs(self) -> int:
        return self.dim

    n_outputs = n_inputs

    @property
    def n_ref(self) -> int:
        return 2 * self.dim

    def layout(self) -> BoundLayout:
        """The parameter and state layout (:data:`AXIS_MRAC_LAYOUT`)."""
        return AXIS_MRAC_LAYOUT.bind(dict(d=self.dim, nphi=N_REGRESSORS))

    def kernels(self) -> dict[str, Kernel]:
        return self.layout().kernels(
            axis_mrac_init, axis_mrac_sample, axis_mrac_control, axis_mrac_advance
        )

    def pack(self, h: float) -> np.ndarray:
        ead = math.exp(self.a_m * h)
        return self.layout().pack(
            dict(
                a_m=self.a_m,
                b=self.b_nom,
                gx=self.gamma,
                gr=self.gamma,
                kx0=(self.a_m - self.a_nom) / self.b_nom,
                gt=self.gamma,
                ead=ead,
                phd=(ead - 1.0) / self.a_m,
                h=h,
            )
        )
