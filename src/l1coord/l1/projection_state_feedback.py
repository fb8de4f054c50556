"""SISO L1 state feedback with the projection-based adaptive law.

:class:`L1ProjectionStateFeedback` is the controller of C. Cao and N. Hovakimyan,
"Design and analysis of a novel L1 adaptive control architecture with guaranteed
transient performance", IEEE TAC 53(2), 2008, for the SISO matched plant
``x' = A_m x + b (omega u + theta^T x + sigma)``, on the compiled engine.
Hybrid timing (docs/kernels.md): the laws are integrated by forward Euler over each
step ``h``; the predictor, the filter and the desired system advance by their exact
zero-order-hold matrices.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

from .._validate import as_square, as_vector, check_hurwitz, positive, steps_per
from ..errors import ParameterTypeError, ValidationError, describe
from ..lti import StateSpace, as_state_space, zoh_matrices
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants
from .filter_check import check_filter_requirements, integrator, omega_interval
from .projection import ProjectionBound, project

__all__ = [
    "L1ProjectionStateFeedback",
    "PROJECTION_LAYOUT",
    "pj_init",
    "pj_sample",
    "pj_control",
    "pj_advance",
]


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
class L1ProjectionStateFeedback(LayoutController):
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
        lo, hi = omega_interval(self.omega_range)
        if not lo < hi:
            raise ValidationError(describe("omega_range", "lo < hi", self.omega_range))
        positive("omega_epsilon", self.omega_epsilon)
        Q = np.eye(n) if self.Q is None else as_square("Q", self.Q, n)
        if not np.allclose(Q, Q.T) or np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] <= 0:
            raise ValidationError(describe("Q", "a symmetric positive definite matrix", Q.tolist()))
        Dsys = integrator(1) if self.D is None else as_state_space(self.D, name="D")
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
        return PROJECTION_LAYOUT.bind(dict(n=self.A_m.shape[0], nd=self.D.n_states))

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
            dict(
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
        )
