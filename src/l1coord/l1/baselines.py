"""Baseline controllers to compare L1 adaptive control against: nominal control and MRAC.

Both follow the controller protocol of the engine (``T_s``, ``n_inputs``,
``n_outputs``, ``n_ref``, ``n_state``, ``kernels()``, ``pack(h)``,
``state_layout()``), so they plug in wherever an L1 controller does.

* :class:`NominalController` -- a fixed-gain controller designed on a *stated nominal
  model* ``y' = A_nom y + B_nom u + d_nom`` of the plant, with no adaptation: it places
  the nominal closed loop at the same ``A_m`` as the L1 design (dynamic inversion of the
  nominal input gain plus ``A_m`` feedback).  :func:`nominal_state_feedback` and
  :func:`nominal_output_feedback` build it for the two L1 settings.
  Switching adaptation off inside an L1 loop is **not** a baseline: for the chapter-2
  output-feedback controller ``sigma_hat = 0`` leaves ``u = B_m^-1 k_g r``, pure
  feed-forward with no feedback at all.
* :class:`MRACController` -- Lyapunov model-reference adaptive control for plants affine
  in ``u`` with a known regressor, in the form of E. Lavretsky and K. A. Wise, *Robust
  and Adaptive Control*, Springer 2013, chapter 9 (also P. Ioannou and J. Sun, *Robust
  Adaptive Control*, 1996, chapter 8).  It is defined only where a regressor is: a
  non-affine output-feedback plant such as the chapter-2 example
  (``(5 + cos(x1 u1)) u1``) has no ``theta^T phi`` form, and no MRAC is offered for it.
"""

from __future__ import annotations

import inspect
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
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..filters import LowPassFilter
from ..lti import zoh_matrices
from ..sim.codegen import Kernel
from ..sim.layout import BoundLayout, Layout, layout_constants
from .projection import ProjectionBound, project

__all__ = [
    "NominalController",
    "MRACController",
    "NOMINAL_LAYOUT",
    "MRAC_LAYOUT",
    "nominal_state_feedback",
    "nominal_output_feedback",
]


def _matrix(name, value, rows, cols=None):
    arr = np.atleast_2d(np.asarray(value, dtype=float)) if np.ndim(value) < 2 else value
    if cols is None:
        arr = np.reshape(arr, (rows, -1)) if np.size(arr) % rows == 0 else arr
        return as_array(name, arr, ndim=2, shape=(rows, None))
    return as_array(name, arr, ndim=2, shape=(rows, cols))


# --------------------------------------------------------------------------- nominal

#: Parameters and state of :class:`NominalController`.  ``tr = 1`` marks the trajectory
#: reference ``[y*, y*']``: the desired system is then ``y*`` itself, and only the blocks of
#: that mode have a non-zero size.
NOMINAL_LAYOUT = Layout(
    name="nominal controller",
    sizes=("p", "m", "nr", "nf", "nz", "tr"),
    params=(
        ("kx", ("m", "(1 - tr) * p")),  # K_x
        ("u0", "(1 - tr) * m"),  # u_0
        ("kr", ("m", "(1 - tr) * nr")),  # K_r
        ("fc", ("nr", "nf")),  # prefilter, discretised
        ("fd", ("(1 - tr) * nr", "nr")),
        ("fa", ("nf", "nf")),
        ("fb", ("nf", "nr")),
        ("ad", ("(1 - tr) * p", "p")),  # desired system, discretised
        ("pg", ("(1 - tr) * p", "nr")),
        ("cz", ("nz", "p")),  # performance output
        ("am", ("tr * p", "p")),  # trajectory mode: A_m, A_nom, B_nom^-1
        ("anom", ("tr * p", "p")),
        ("bi", ("tr * m", "p")),
    ),
    state=(
        ("eta", "nf"),
        ("x_des", "(1 - tr) * p", "state"),
        ("y_des", "nz", "reference"),
        ("y_star", "tr * p", "axis"),
        ("v_dot_target", "tr * p", "axis"),
        ("work", "(1 - tr) * max(nr, p + nf)"),
    ),
)


def nom_init(t, y, ref, pc, cs):
    """Prefilter at rest, ``y_des(0) = y(0)``; with a trajectory, ``cs`` keeps ``y*``."""
    p, tr, s_x_des, s_y_star = layout_constants()
    if tr == 1:
        for i in range(p):
            cs[s_y_star + i] = ref[i]
        return
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(p):
        cs[s_x_des + i] = y[i]


def nom_sample(t, y, ref, pc, cs):
    """No adaptation."""
    return


def nom_control(t, y, ref, pc, cs, u):
    """``u = K_x y + u_0 + K_r r_f``, ``r_f = C_f eta + D_f r``; ``z_des = C_z y_des``.

    With a trajectory ``[y*, y*']``: ``u = B_nom^-1 (y*' + A_m (y - y*) - A_nom y)``.
    """
    p, m, nr, nf, nz, tr, o_kx, o_u0, o_kr, o_fc, o_fd, o_cz, o_am, o_anom, o_bi = (
        layout_constants()
    )
    s_eta, s_x_des, s_y_des, s_y_star, s_v_dot_target, s_work = layout_constants()
    if tr == 1:
        for i in range(p):
            s = ref[p + i]
            for j in range(p):
                s += pc[o_am + i * p + j] * (y[j] - ref[j]) - pc[o_anom + i * p + j] * y[j]
            cs[s_v_dot_target + i] = s
            cs[s_y_star + i] = ref[i]
        for i in range(m):
            acc = 0.0
            for j in range(p):
                acc += pc[o_bi + i * p + j] * cs[s_v_dot_target + j]
            u[i] = acc
        return
    w = s_work
    for i in range(nr):
        s = 0.0
        for j in range(nf):
            s += pc[o_fc + i * nf + j] * cs[s_eta + j]
        for j in range(nr):
            s += pc[o_fd + i * nr + j] * ref[j]
        cs[w + i] = s
    for i in range(m):
        s = pc[o_u0 + i]
        for j in range(p):
            s += pc[o_kx + i * p + j] * y[j]
        for j in range(nr):
            s += pc[o_kr + i * nr + j] * cs[w + j]
        u[i] = s
    for i in range(nz):
        s = 0.0
        for j in range(p):
            s += pc[o_cz + i * p + j] * cs[s_x_des + j]
        cs[s_y_des + i] = s


def nom_advance(t, y, ref, u, pc, cs):
    """Exact step of the prefilter and the desired system, ``r`` held (a trajectory: none)."""
    p, nr, nf, tr, o_fa, o_fb, o_ad, o_pg, s_eta, s_x_des, s_work = layout_constants()
    if tr == 1:
        return
    w = s_work
    for i in range(nf):
        s = 0.0
        for j in range(nf):
            s += pc[o_fa + i * nf + j] * cs[s_eta + j]
        for j in range(nr):
            s += pc[o_fb + i * nr + j] * ref[j]
        cs[w + i] = s
    for i in range(p):
        s = 0.0
        for j in range(p):
            s += pc[o_ad + i * p + j] * cs[s_x_des + j]
        for j in range(nr):
            s += pc[o_pg + i * nr + j] * ref[j]
        cs[w + nf + i] = s
    for i in range(nf):
        cs[s_eta + i] = cs[w + i]
    for i in range(p):
        cs[s_x_des + i] = cs[w + nf + i]


@dataclass(frozen=True, eq=False)
class NominalController:
    """Fixed-gain controller designed on a stated nominal model; no adaptation.

    Nominal model of the measured output (or state) ``y`` in R^p:
    ``y' = A_nom y + B_nom u + d_nom``.  Desired system (the one the L1 design uses):
    ``y_des' = A_m y_des + G_r r``.  Dynamic inversion of the nominal model:

    .. math::

        u = B_{nom}^{+}\\big((A_m - A_{nom})\\,y - d_{nom} + G_r\\,r_f\\big),

    which makes the nominal closed loop ``y' = A_m y + G_r r_f`` exactly.  It requires
    ``(A_m - A_nom)``, ``d_nom`` and ``G_r`` in the range of ``B_nom`` (checked; for a
    square nonsingular ``B_nom`` always true).  ``r_f = r``, or the reference through an
    optional ``prefilter`` (e.g. the L1 filter ``C(s)``, so that with zero uncertainty the
    nominal loop equals the L1 loop).

    With ``reference_input="trajectory"`` the reference input is ``[y*, y*']`` (a desired
    output and its derivative, as a tracker of the chapter-5 framework receives), the
    target dynamics are ``y' - y*' = A_m (y - y*)`` and the control is evaluated as
    ``u = B_nom^-1 (y*' + A_m (y - y*) - A_nom y)`` (``G_r r := y*' - A_m y*``, as
    :class:`~l1coord.l1.L1OutputFeedback` does); ``B_nom`` must then be square and
    nonsingular, and ``G_r``, ``d_nom``, ``prefilter`` and ``C_out`` are not used.  The
    desired output is ``y*`` itself, recorded as ``y_star``, with the target
    ``v_dot_target = y*' + A_m (y - y*) - A_nom y``.

    Parameters
    ----------
    A_m : (p, p) array_like
        Hurwitz desired matrix.
    B_nom : (p, m) array_like
        Nominal input matrix (full column rank).
    G_r : (p, n_ref) array_like, optional
        Reference input of the desired system; ``-A_m`` (unit DC gain) by default.  With a
        trajectory reference it is ``[-A_m, I]`` and may not be given.
    A_nom : (p, p) array_like, optional
        Nominal state matrix (zero by default).
    d_nom : (p,) array_like, optional
        Nominal constant drift (zero by default).
    prefilter : LowPassFilter, optional
        ``n_ref``-channel filter on ``r``.
    C_out : (n_z, p) array_like, optional
        Performance output; when given ``z_des = C_out y_des`` is recorded as ``y_des``
        and the desired state as ``x_des``.
    T_s : float or None
        Period of the (empty) sample kernel; the default integration step.  ``None``
        (nothing is sampled) for a tracker of the framework, whose loop samples nothing;
        the single-plant engine needs a period.
    reference_input : {"r", "trajectory"}
        ``"r"``: the reference input is ``r``; ``"trajectory"``: ``[y*, y*']`` (above).
    """

    A_m: np.ndarray
    B_nom: np.ndarray
    G_r: np.ndarray | None = None
    A_nom: np.ndarray | None = None
    d_nom: np.ndarray | None = None
    prefilter: LowPassFilter | None = None
    C_out: np.ndarray | None = None
    T_s: float | None = 1e-3
    reference_input: str = "r"
    K_x: np.ndarray = field(init=False, repr=False)
    K_r: np.ndarray = field(init=False, repr=False)
    u_0: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.reference_input not in ("r", "trajectory"):
            raise ValidationError(
                describe("reference_input", "'r' or 'trajectory'", self.reference_input)
            )
        A_m = as_square("A_m", self.A_m)
        p = A_m.shape[0]
        check_hurwitz("A_m", A_m)
        trajectory = self.reference_input == "trajectory"
        if trajectory:
            for name in ("G_r", "d_nom", "prefilter", "C_out"):
                if getattr(self, name) is not None:
                    raise ValidationError(
                        describe(name, "None with reference_input='trajectory'", "a value")
                    )
            B = as_square("B_nom", self.B_nom, p)
            if abs(np.linalg.det(B)) < 1e-12:
                raise ValidationError(describe("B_nom", "a nonsingular matrix", B.tolist()))
        else:
            B = _matrix("B_nom", self.B_nom, p)
        m = B.shape[1]
        if np.linalg.matrix_rank(B) < m:
            raise ValidationError(describe("B_nom", "full column rank", B.tolist()))
        if trajectory:
            G_r = np.hstack([-A_m, np.eye(p)])
        else:
            G_r = -A_m if self.G_r is None else _matrix("G_r", self.G_r, p)
        A_nom = np.zeros((p, p)) if self.A_nom is None else as_square("A_nom", self.A_nom, p)
        d_nom = np.zeros(p) if self.d_nom is None else as_vector("d_nom", self.d_nom, p)
        Bp = np.linalg.pinv(B)
        for name, M in (("A_nom", A_m - A_nom), ("d_nom", d_nom[:, None]), ("G_r", G_r)):
            res = np.abs(M - B @ (Bp @ M)).max()
            if res > 1e-9 * max(1.0, np.abs(M).max()):
                raise ValidationError(
                    describe(
                        name,
                        "a nominal model that input B_nom can bring to A_m (A_m - A_nom, "
                        "d_nom and G_r in the range of B_nom)",
                        f"residual {res:.3g}",
                    )
                )
        if self.prefilter is not None:
            if not isinstance(self.prefilter, LowPassFilter):
                raise ParameterTypeError(
                    describe("prefilter", "an l1coord LowPassFilter", self.prefilter)
                )
            if self.prefilter.size != G_r.shape[1]:
                raise ShapeError(
                    describe("prefilter", f"{G_r.shape[1]} channels", self.prefilter.size)
                )
        C_out = (
            None
            if self.C_out is None
            else as_array("C_out", np.reshape(self.C_out, (-1, p)), ndim=2)
        )
        T_s = None if self.T_s is None else positive("T_s", self.T_s)
        for key, val in (
            ("A_m", A_m),
            ("B_nom", B),
            ("G_r", G_r),
            ("A_nom", A_nom),
            ("d_nom", d_nom),
            ("C_out", C_out),
            ("T_s", T_s),
            ("K_x", Bp @ (A_m - A_nom)),
            ("K_r", Bp @ G_r),
            ("u_0", -Bp @ d_nom),
        ):
            object.__setattr__(self, key, val)

    @property
    def n_outputs(self) -> int:
        return self.A_m.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B_nom.shape[1]

    @property
    def n_ref(self) -> int:
        return self.G_r.shape[1]

    def layout(self) -> BoundLayout:
        """The parameter and state layout of this design (:data:`NOMINAL_LAYOUT`)."""
        return NOMINAL_LAYOUT.bind(
            p=self.n_outputs,
            m=self.n_inputs,
            nr=self.n_ref,
            nf=0 if self.prefilter is None else self.prefilter.n_states,
            nz=0 if self.C_out is None else self.C_out.shape[0],
            tr=int(self.reference_input == "trajectory"),
        )

    @property
    def n_state(self) -> int:
        return self.layout().n_state

    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        rec = self.layout().state_layout()
        if self.C_out is None and self.reference_input == "r":  # desired state = output
            return {"y_des": (*rec["x_des"][:2], "output")}
        return rec

    def kernels(self) -> dict[str, Kernel]:
        return self.layout().kernels(nom_init, nom_sample, nom_control, nom_advance)

    def sample_steps(self, h: float) -> int:
        return 1 if self.T_s is None else steps_per("T_s", self.T_s, h)

    def pack(self, h: float) -> np.ndarray:
        self.sample_steps(h)
        lay = self.layout()
        if self.reference_input == "trajectory":
            e = np.zeros((self.n_inputs, 0))
            return lay.pack(
                kx=e,
                u0=np.zeros(0),
                kr=e,
                fc=np.zeros((self.n_ref, 0)),
                fd=np.zeros((0, self.n_ref)),
                fa=np.zeros((0, 0)),
                fb=np.zeros((0, self.n_ref)),
                ad=np.zeros((0, self.n_outputs)),
                pg=np.zeros((0, self.n_ref)),
                cz=np.zeros((0, self.n_outputs)),
                am=self.A_m,
                anom=self.A_nom,
                bi=np.linalg.inv(self.B_nom),
            )
        p, nr, nf = (lay.sizes[k] for k in ("p", "nr", "nf"))
        if self.prefilter is None:
            Fc, Fd, Fa, Fb = np.zeros((nr, 0)), np.eye(nr), np.zeros((0, 0)), np.zeros((0, nr))
        else:
            fs = self.prefilter.system
            Fa, Fb = zoh_matrices(fs.A, fs.B, h)
            Fc, Fd = fs.C, fs.D
        Ad, Pg = zoh_matrices(self.A_m, self.G_r, h)
        Cz = np.zeros((0, p)) if self.C_out is None else self.C_out
        e = np.zeros((0, p))
        return lay.pack(
            kx=self.K_x,
            u0=self.u_0,
            kr=self.K_r,
            fc=Fc,
            fd=Fd,
            fa=Fa,
            fb=Fb,
            ad=Ad,
            pg=Pg,
            cz=Cz,
            am=e,
            anom=e,
            bi=np.zeros((0, p)),
        )


def nominal_state_feedback(
    A_m,
    B_m,
    C,
    *,
    omega_0: float = 1.0,
    A_nom=None,
    prefilter: LowPassFilter | None = None,
    T_s: float = 1e-3,
) -> NominalController:
    """Nominal controller for the state-feedback L1 setting.

    Nominal model ``x' = A_nom x + B_m omega_0 u`` (``A_nom = A_m`` by default), desired
    system ``x_des' = A_m x_des + B_m K_g r`` with ``K_g = -(C A_m^-1 B_m)^-1`` (as
    :class:`l1coord.l1.L1StateFeedback`): ``u = (K_g r_f - K_x x) / omega_0`` with
    ``B_m K_x = A_nom - A_m``.
    """
    A_m = as_square("A_m", A_m)
    n = A_m.shape[0]
    B_m = _matrix("B_m", B_m, n)
    C = as_array("C", np.reshape(C, (-1, n)), ndim=2)
    w0 = positive("omega_0", omega_0)
    K_g = -np.linalg.inv(C @ np.linalg.solve(A_m, B_m))
    return NominalController(
        A_m=A_m,
        B_nom=w0 * B_m,
        G_r=B_m @ K_g,
        A_nom=A_m if A_nom is None else A_nom,
        prefilter=prefilter,
        C_out=C,
        T_s=T_s,
    )


def nominal_output_feedback(
    A_m, B_nom, *, k_g=None, A_nom=None, d_nom=None, T_s: float = 1e-3
) -> NominalController:
    """Nominal controller for the chapter-2 setting (measured output ``y``, ``m = p``).

    Stated nominal model ``y' = A_nom y + B_nom u + d_nom``; desired system (2.2.5)
    ``y_des' = A_m y_des + k_g r`` (``k_g = -A_m`` by default); control
    ``u = B_nom^-1 (A_m y + k_g r - A_nom y - d_nom)``.  For the section-2.4 plant a
    stated nominal model is its linearisation at the origin with the mean input gains:
    ``A_nom = diag(-1/2, 0)``, ``B_nom = diag(6, 0.3)``, ``d_nom = (0.1, 0)``.
    """
    A_m = as_square("A_m", A_m)
    k_g = -A_m if k_g is None else as_square("k_g", k_g, A_m.shape[0])
    return NominalController(A_m=A_m, B_nom=B_nom, G_r=k_g, A_nom=A_nom, d_nom=d_nom, T_s=T_s)


# --------------------------------------------------------------------------- MRAC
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
    # ctrl_phi: the regressor kernel, bound beside this one in the generated loop module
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
    # ctrl_phi: the regressor kernel, bound beside this one in the generated loop module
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
class MRACController:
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
        B = _matrix("B", self.B, n)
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
            n=self.n_outputs,
            m=m,
            nr=m,
            nphi=self.n_phi,
            npp=self.phi_params.size,
            proj=0 if self.projection is None else 1,
        )

    @property
    def n_state(self) -> int:
        return self.layout().n_state

    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        return self.layout().state_layout()

    def kernels(self) -> dict[str, Kernel]:
        return {
            **self.layout().kernels(mrac_init, mrac_sample, mrac_control, mrac_advance),
            "ctrl_phi": Kernel(self.phi, role="MRAC regressor"),
            "_project_nb": Kernel(project, role="projection operator"),
        }

    def sample_steps(self, h: float) -> int:
        return steps_per("T_s", self.T_s, h)

    def pack(self, h: float) -> np.ndarray:
        self.sample_steps(h)
        Ad, Pg = zoh_matrices(self.A_m, self.B @ self.K_g, h)
        return self.layout().pack(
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
