"""Nominal control: a fixed-gain controller designed on a stated nominal model.

:class:`NominalController` places the nominal closed loop at the ``A_m`` of the L1
design by dynamic inversion of the nominal input gain, with no adaptation;
:func:`nominal_state_feedback` and :func:`nominal_output_feedback` build it for the two
L1 settings, and a trajectory reference ``[y*, y*']`` makes it the nominal tracker of
the chapter-5 framework.  See :mod:`l1coord.l1.baselines`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import (
    as_array,
    as_square,
    as_vector,
    check_hurwitz,
    positive,
    steps_per,
)
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..filters import LowPassFilter
from ..lti import zoh_matrices
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants

__all__ = [
    "NOMINAL_LAYOUT",
    "NOMINAL_OUTPUT_LAYOUT",
    "NominalController",
    "nominal_output_feedback",
    "nominal_state_feedback",
    "rows_matrix",
]


def rows_matrix(name, value, rows, cols=None):
    """``value`` as a matrix of ``rows`` rows (and ``cols`` columns when given)."""
    arr = np.atleast_2d(np.asarray(value, dtype=float)) if np.ndim(value) < 2 else value
    if cols is None:
        arr = np.reshape(arr, (rows, -1)) if np.size(arr) % rows == 0 else arr
        return as_array(name, arr, ndim=2, shape=(rows, None))
    return as_array(name, arr, ndim=2, shape=(rows, cols))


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


#: :data:`NOMINAL_LAYOUT` without a performance output: the desired state is the desired
#: output, recorded as ``y_des``.
NOMINAL_OUTPUT_LAYOUT = Layout(
    name=NOMINAL_LAYOUT.name,
    sizes=NOMINAL_LAYOUT.sizes,
    params=NOMINAL_LAYOUT.params,
    state=(
        ("eta", "nf"),
        ("x_des", "(1 - tr) * p", "output", "y_des"),
        ("y_des", "nz"),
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
class NominalController(LayoutController):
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
            B = rows_matrix("B_nom", self.B_nom, p)
        m = B.shape[1]
        if np.linalg.matrix_rank(B) < m:
            raise ValidationError(describe("B_nom", "full column rank", B.tolist()))
        if trajectory:
            G_r = np.hstack([-A_m, np.eye(p)])
        else:
            G_r = -A_m if self.G_r is None else rows_matrix("G_r", self.G_r, p)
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
        """The parameter and state layout of this design (:data:`NOMINAL_LAYOUT`, or
        :data:`NOMINAL_OUTPUT_LAYOUT` without ``C_out``)."""
        output = self.C_out is None and self.reference_input == "r"
        return (NOMINAL_OUTPUT_LAYOUT if output else NOMINAL_LAYOUT).bind(
            dict(
                p=self.n_outputs,
                m=self.n_inputs,
                nr=self.n_ref,
                nf=0 if self.prefilter is None else self.prefilter.n_states,
                nz=0 if self.C_out is None else self.C_out.shape[0],
                tr=int(self.reference_input == "trajectory"),
            )
        )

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
                dict(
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
            dict(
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
    B_m = rows_matrix("B_m", B_m, n)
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
