"""L1 adaptive output feedback for non-affine MIMO nonlinear plants (chapter 2).

Controller of section 2.3.1:

* output predictor (2.3.1): ``yhat' = A_m yhat + B_m u + sigma_hat``, ``yhat(0) = y(0)``;
* piecewise-constant adaptive law (2.3.2):
  ``sigma_hat(t) = -Phi(T_s)^-1 e^(A_m T_s) ytilde(i T_s)`` on ``[i T_s, (i+1) T_s)``,
  ``ytilde = yhat - y``;
* control (2.3.3)-(2.3.4): ``u = u_ad + B_m^-1 k_g r``, ``u_ad(s) = -B_m^-1 C(s) sigma_hat(s)``
  with the low-pass filter ``C(s) = -(sI - kW)^-1 kW``;
* desired system (2.2.5): ``y_des' = A_m y_des + k_g r``.

Reading of the printed text (documented in docs/chapter2.md):

* **feed-forward gain.**  Section 2.4 prints ``k_g = -B_m^-1 A_m``.  With
  ``u = ... + B_m^-1 k_g r`` that gives ``y_2 -> r/5`` for ``B_m = diag(1, 5)``,
  while figure 2.4.1 shows ``y_2`` tracking ``r``.  The reading that reproduces
  the figure is ``k_g = -A_m`` in (2.2.5), the "conventional choice" stated
  below (2.2.5); that is the default here.
* **sign of Assumption 2.2.1.**  The analysis needs ``-(df/du) B_m^-1 W``
  positive definite, not ``(df/du) B_m^-1 W`` as printed.  The printed (2.3.35)
  agrees with the printed assumption, but it inherits a sign slip of (2.3.30):
  differentiating (2.3.7), ``u_ref = B_m^-1 k_g r - B_m^-1 C(s) sigma_ref``, gives
  ``u_ref' = B_m^-1 k_g r' - B_m^-1 nu_ref'`` (printed: ``+ B_m^-1 nu_ref'``), hence
  with (2.3.34) ``u_ref' = B_m^-1 k_g r' + k B_m^-1 W psi_ref``.  (2.3.81) carries
  the correct sign, and the chapter's own example (``W = -I``) meets the corrected
  condition near the origin.  See :mod:`l1coord.l1.design`.

In the compiled loop the controller is stepped exactly: the control ``u`` is
held over each integration step ``h`` and the linear predictor, filter and
desired system advance by their exact zero-order-hold matrices; the adaptive
law runs every ``T_s`` (an integer multiple of ``h``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_square, check_hurwitz, check_nonsingular, positive, steps_per
from ..errors import ShapeError, ValidationError, describe
from ..filters import LowPassFilter, chapter2_filter
from ..lti import expm, zoh_matrices
from ..sim.codegen import Kernel
from ..sim.controller import LayoutController
from ..sim.layout import BoundLayout, Layout, layout_constants
from .phi import phi_inverse

__all__ = ["L1OutputFeedback", "LAYOUT", "of_init", "of_sample", "of_control", "of_advance"]


#: Parameters and state of the controller.  ``dg = 1`` marks a design whose every matrix is
#: diagonal (block-diagonal ``[-A_m, I]`` for the trajectory input): the kernels then skip
#: the entries that are zero by structure, so that the compiled loop does the work of the
#: scalar channels only.
LAYOUT = Layout(
    name="L1 output feedback",
    sizes=("m", "nf", "nr", "dg"),
    params=(
        ("ad", ("m", "m")),  # e^(A_m h)
        ("ph", ("m", "m")),  # Gamma(h) = A_m^-1 (e^(A_m h) - I)
        ("ks", ("m", "m")),  # -Phi(T_s)^-1 e^(A_m T_s)
        ("fa", ("nf", "nf")),  # filter, discretised
        ("fb", ("nf", "m")),
        ("fc", ("m", "nf")),
        ("fd", ("m", "m")),
        ("bm", ("m", "m")),  # B_m
        ("bi", ("m", "m")),  # B_m^-1
        ("kg", ("m", "nr")),  # feed-forward matrix G, k_g r = G ref
    ),
    state=(
        ("yhat", "m", "output"),
        ("sigma_hat", "m", "output"),
        ("eta", "nf", "filter_state"),
        ("y_des", "m", "output"),
        ("u_ad", "m", "input"),
        ("work", "max(4 * m, nf)"),
    ),
)


def of_init(t, y, ref, pc, cs):
    """``yhat(0) = y(0)``, ``sigma_hat = 0``, filter at rest, ``y_des(0) = y(0)``."""
    m, s_yhat, s_y_des = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for i in range(m):
        cs[s_yhat + i] = y[i]
        cs[s_y_des + i] = y[i]


def of_sample(t, y, ref, pc, cs):
    """Adaptive law (2.3.2): ``sigma_hat = -Phi(T_s)^-1 e^(A_m T_s) (yhat - y)``."""
    m, dg, o_ks, s_yhat, s_sigma_hat, s_work = layout_constants()
    w = s_work
    for i in range(m):
        cs[w + i] = cs[s_yhat + i] - y[i]
    for i in range(m):
        s = 0.0
        for j in range(m):
            if dg == 1 and j != i:
                continue
            s += pc[o_ks + i * m + j] * cs[w + j]
        cs[s_sigma_hat + i] = s


def of_control(t, y, ref, pc, cs, u):
    """Control (2.3.3)-(2.3.4): ``u = B_m^-1 (k_g r - nu)``, ``nu = C(s) sigma_hat``."""
    m, nf, nr, dg, o_fc, o_fd, o_bi, o_kg, s_sigma_hat, s_eta, s_u_ad, s_work = layout_constants()
    e = s_eta
    w = s_work
    for i in range(m):
        nu = 0.0
        for j in range(nf):
            if dg == 1 and j != i:
                continue
            nu += pc[o_fc + i * nf + j] * cs[e + j]
        for j in range(m):
            if dg == 1 and j != i:
                continue
            nu += pc[o_fd + i * m + j] * cs[s_sigma_hat + j]
        ff = 0.0
        for j in range(nr):
            if dg == 1 and j % m != i:
                continue
            ff += pc[o_kg + i * nr + j] * ref[j]
        cs[w + i] = nu
        cs[w + m + i] = ff - nu
    for i in range(m):
        s = 0.0
        a = 0.0
        for j in range(m):
            if dg == 1 and j != i:
                continue
            s += pc[o_bi + i * m + j] * cs[w + m + j]
            a -= pc[o_bi + i * m + j] * cs[w + j]
        u[i] = s
        cs[s_u_ad + i] = a


def of_advance(t, y, ref, u, pc, cs):
    """Exact step over ``h`` of predictor, filter and desired system, inputs held."""
    (
        m,
        nf,
        nr,
        dg,
        o_ad,
        o_ph,
        o_fa,
        o_fb,
        o_bm,
        o_kg,
        s_yhat,
        s_sigma_hat,
        s_eta,
        s_y_des,
        s_work,
    ) = layout_constants()
    e = s_eta
    d = s_y_des
    w = s_work
    # predictor input B_m u + sigma_hat, and desired-system input k_g r
    for i in range(m):
        s = cs[s_sigma_hat + i]
        g = 0.0
        for j in range(m):
            if dg == 1 and j != i:
                continue
            s += pc[o_bm + i * m + j] * u[j]
        for j in range(nr):
            if dg == 1 and j % m != i:
                continue
            g += pc[o_kg + i * nr + j] * ref[j]
        cs[w + i] = s
        cs[w + m + i] = g
    for i in range(m):
        a = 0.0
        b = 0.0
        for j in range(m):
            if dg == 1 and j != i:
                continue
            a += pc[o_ad + i * m + j] * cs[s_yhat + j] + pc[o_ph + i * m + j] * cs[w + j]
            b += pc[o_ad + i * m + j] * cs[d + j] + pc[o_ph + i * m + j] * cs[w + m + j]
        cs[w + 2 * m + i] = a
        cs[w + 3 * m + i] = b
    for i in range(m):
        cs[s_yhat + i] = cs[w + 2 * m + i]
        cs[d + i] = cs[w + 3 * m + i]
    # filter state
    for i in range(nf):
        s = 0.0
        for j in range(nf):
            if dg == 1 and j != i:
                continue
            s += pc[o_fa + i * nf + j] * cs[e + j]
        for j in range(m):
            if dg == 1 and j != i:
                continue
            s += pc[o_fb + i * m + j] * cs[s_sigma_hat + j]
        cs[w + i] = s
    for i in range(nf):
        cs[e + i] = cs[w + i]


@dataclass(frozen=True, eq=False)
class L1OutputFeedback(LayoutController):
    """Chapter-2 L1 adaptive output-feedback controller (eqs. 2.3.1-2.3.4).

    Parameters
    ----------
    A_m : (m, m) array_like
        Hurwitz matrix of the predictor and the desired system.
    B_m : (m, m) array_like
        Nonsingular input matrix of the predictor.
    W : (m, m) array_like
        Nonsingular Hurwitz matrix of the filter (Assumption 2.2.1).
    k : float
        Positive filter gain.
    T_s : float
        Positive adaptation period of the piecewise-constant law.
    k_g : (m, m) array_like, optional
        Feed-forward gain of the desired system (2.2.5); ``-A_m`` (unit DC gain)
        by default.  See the module docstring for the reading of section 2.4.
    filter : LowPassFilter, optional
        Replaces ``C(s) = -(sI - kW)^-1 kW`` by another stable, strictly proper
        filter with ``C(0) = I``; ``k`` and ``W`` then only document the design.
    reference_input : {"r", "trajectory"}
        ``"r"``: the reference input is ``r`` and the desired system is (2.2.5).
        ``"trajectory"``: the reference input is ``[y*, y*']`` (a desired output and
        its derivative, as a tracker of the chapter-5 framework receives) and
        ``k_g r := y*' - A_m y*``, so the desired system ``y_des' = A_m y_des +
        y*' - A_m y*`` reproduces ``y*`` (``k_g`` is then unused).
    """

    A_m: np.ndarray
    B_m: np.ndarray
    W: np.ndarray
    k: float
    T_s: float
    k_g: np.ndarray | None = None
    filter: LowPassFilter | None = None
    reference_input: str = "r"

    def __post_init__(self):
        if self.reference_input not in ("r", "trajectory"):
            raise ValidationError(
                describe("reference_input", "'r' or 'trajectory'", self.reference_input)
            )
        A_m = as_square("A_m", self.A_m)
        m = A_m.shape[0]
        check_hurwitz("A_m", A_m)
        B_m = as_square("B_m", self.B_m, m)
        check_nonsingular("B_m", B_m)
        W = as_square("W", self.W, m)
        k = positive("k", self.k)
        T_s = positive("T_s", self.T_s)
        filt = chapter2_filter(k, W) if self.filter is None else self.filter
        if not isinstance(filt, LowPassFilter):
            raise ValidationError(describe("filter", "an l1coord.filters.LowPassFilter", filt))
        if filt.size != m:
            raise ShapeError(describe("filter", f"{m} channels", filt.size))
        k_g = -A_m if self.k_g is None else as_square("k_g", self.k_g, m)
        for key, val in (
            ("A_m", A_m),
            ("B_m", B_m),
            ("W", W),
            ("k", k),
            ("T_s", T_s),
            ("k_g", k_g),
            ("filter", filt),
        ):
            object.__setattr__(self, key, val)

    # -- sizes -------------------------------------------------------------------------
    @property
    def n_outputs(self) -> int:
        return self.A_m.shape[0]

    n_inputs = n_outputs

    @property
    def n_ref(self) -> int:
        """Size of the reference input: ``m`` (``r``) or ``2 m`` (``[y*, y*']``)."""
        return self.n_outputs * (2 if self.reference_input == "trajectory" else 1)

    def feedforward_matrix(self) -> np.ndarray:
        """``G`` with ``k_g r = G ref``: ``k_g`` for ``reference_input="r"``, and
        ``[-A_m, I]`` for ``"trajectory"`` (``k_g r := y*' - A_m y*``: the tracker of the
        chapter-5 framework, section 5.2.2, our construction)."""
        if self.reference_input == "r":
            return self.k_g
        return np.hstack([-self.A_m, np.eye(self.n_outputs)])

    def layout(self) -> BoundLayout:
        """The parameter and state layout of this design (:data:`LAYOUT`, bound to its sizes)."""
        return LAYOUT.bind(
            dict(m=self.n_outputs, nf=self.filter.n_states, nr=self.n_ref, dg=self._diagonal())
        )

    # -- compiled form -----------------------------------------------------------------
    def kernels(self) -> dict[str, Kernel]:
        """The kernels, specialised to this controller's sizes (``m``, filter order)."""
        return self.layout().kernels(of_init, of_sample, of_control, of_advance)

    def sample_steps(self, h: float) -> int:
        """``T_s / h``, refusing a ``T_s`` that is not an integer multiple of ``h``."""
        return steps_per("T_s", self.T_s, h)

    def pack(self, h: float) -> np.ndarray:
        """Parameter vector of the kernels for the integration step ``h``."""
        self.sample_steps(h)
        m = self.n_outputs
        Ad, Ph = zoh_matrices(self.A_m, np.eye(m), h)
        Ks = self.adaptation_gain()
        Fa, Fb = self.filter.discretize(h)
        fs = self.filter.system
        return self.layout().pack(
            dict(
                ad=Ad,
                ph=Ph,
                ks=Ks,
                fa=Fa,
                fb=Fb,
                fc=fs.C,
                fd=fs.D,
                bm=self.B_m,
                bi=np.linalg.inv(self.B_m),
                kg=self.feedforward_matrix(),
            )
        )

    def _diagonal(self) -> int:
        """1 when every matrix of the design is diagonal (structure the kernels exploit)."""
        fs = self.filter.system
        if self.filter.n_states != self.n_outputs:
            return 0
        mats = [self.A_m, self.B_m, self.k_g, fs.A, fs.B, fs.C, fs.D]
        return int(all(np.count_nonzero(M - np.diag(np.diag(M))) == 0 for M in mats))

    def adaptation_gain(self) -> np.ndarray:
        """``-Phi(T_s)^-1 e^(A_m T_s)``, the matrix of the adaptive law (2.3.2)."""
        return -phi_inverse(self.A_m, self.T_s) @ expm(self.A_m * self.T_s)
