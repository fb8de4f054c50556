"""Trackers of the chapter-5 framework: one per real agent, pluggable.

A tracker design builds, for each agent, a controller of the engine's protocol
(docs/kernels.md) whose reference input is the tracking reference
``[y*, y*']`` with ``y* = p^id + K_q (q^id - q)`` (our construction of the L1 adaptive
law of section 5.2.2):

* :class:`L1Tracker` -- the chapter-2 L1 output-feedback controller with
  ``k_g r := y*' - A_m y*`` (the default tracker);
* :class:`NominalTracker` -- the nominal baseline
  (:class:`~l1coord.l1.NominalController` with a trajectory reference): feedback
  linearisation of the agent's stated nominal model ``v' = A_nom v + B_nom u`` with the
  same target dynamics, ``u = B_nom^-1 (y*' + A_m (v - y*) - A_nom v)``; no adaptation.
  With ``y* = p^id + K_q (q^id - q)`` this is PD feedback on the tracking error
  (position gain through ``K_q``, velocity gain through ``A_m``);
* :class:`MRACTracker` -- Lyapunov MRAC with a known regressor, for agents whose
  velocity dynamics are affine in ``u`` (it is not defined for non-affine agents).

Trackers receive the measurement ``y = (v, q)`` (the velocity first; the position
of known kinematics second) and the reference ``[y*, y*']``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import finite_float, positive
from ..errors import ParameterTypeError, ValidationError, describe
from ..l1 import L1OutputFeedback, NominalController
from ..models.agents import AbstractAgent
from ..sim.codegen import Kernel
from ..sim.layout import BoundLayout, Layout, layout_constants

__all__ = [
    "L1Tracker",
    "NominalTracker",
    "MRACTracker",
    "MRACVelocityController",
    "tracker_names",
    "N_REGRESSORS",
]


def _agent(agent) -> AbstractAgent:
    if not isinstance(agent, AbstractAgent):
        raise ParameterTypeError(describe("agent", "an l1coord agent model", agent))
    return agent


@dataclass(frozen=True)
class L1Tracker:
    """Chapter-2 L1 output feedback as the tracker of every agent.

    Parameters
    ----------
    a_m : float
        ``A_m = a_m I`` (Hurwitz: ``a_m < 0``).
    k : float
        Filter gain; ``W = w I``.
    T_s : float
        Adaptation period.
    w : float
        ``W = w I`` (Hurwitz: ``w < 0``).

    ``B_m`` is each agent's nominal input matrix ``B_nom``.
    """

    a_m: float = -10.0
    k: float = 100.0
    T_s: float = 1e-4
    w: float = -1.0
    name = "l1"

    def __post_init__(self):
        for key in ("a_m", "w"):
            if finite_float(key, getattr(self, key)) >= 0:
                raise ValidationError(
                    describe(key, "a negative number (Hurwitz)", getattr(self, key))
                )
        positive("k", self.k)
        positive("T_s", self.T_s)

    def controller_for(self, agent) -> L1OutputFeedback:
        agent = _agent(agent)
        d = agent.dim
        _, B_nom = agent.nominal_model()
        return L1OutputFeedback(
            A_m=self.a_m * np.eye(d),
            B_m=B_nom,
            W=self.w * np.eye(d),
            k=self.k,
            T_s=self.T_s,
            reference_input="trajectory",
        )


@dataclass(frozen=True)
class NominalTracker:
    """The nominal baseline tracker: ``A_m = a_m I`` target dynamics on each agent's
    stated nominal model, no adaptation (see :mod:`l1coord.l1.baselines`)."""

    a_m: float = -10.0
    name = "nominal"

    def __post_init__(self):
        if finite_float("a_m", self.a_m) >= 0:
            raise ValidationError(describe("a_m", "a negative number (Hurwitz)", self.a_m))

    def controller_for(self, agent) -> NominalController:
        agent = _agent(agent)
        A_nom, B_nom = agent.nominal_model()
        return NominalController(
            A_m=self.a_m * np.eye(agent.dim),
            B_nom=B_nom,
            A_nom=A_nom,
            T_s=None,
            reference_input="trajectory",
        )


#: Size of the MRAC regressor per axis: ``phi = (v |v|, sin(q) cos(v), 1, v)``.
N_REGRESSORS = 4


#: Parameters and state of :class:`MRACVelocityController`.
MRAC_TRACKER_LAYOUT = Layout(
    name="MRAC tracker",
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


def mrac_init(t, y, ref, pc, cs):
    """``v_m(0) = v(0)``, ``k_x = k_x0``, ``k_r = 1``, ``theta = 0``."""
    d, o_kx0, s_v_model, s_k_x, s_k_r = layout_constants()
    for i in range(cs.shape[0]):
        cs[i] = 0.0
    for k in range(d):
        cs[s_v_model + k] = y[k]
        cs[s_k_x + k] = pc[o_kx0]
        cs[s_k_r + k] = 1.0


def mrac_sample(t, y, ref, pc, cs):
    """The MRAC law is continuous: nothing is sampled."""
    return


def mrac_control(t, y, ref, pc, cs, u):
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


def mrac_advance(t, y, ref, u, pc, cs):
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
class MRACVelocityController:
    """Per-axis Lyapunov MRAC of an affine agent's velocity (see :class:`MRACTracker`)."""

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
        """The parameter and state layout (:data:`MRAC_TRACKER_LAYOUT`)."""
        return MRAC_TRACKER_LAYOUT.bind(d=self.dim, nphi=N_REGRESSORS)

    @property
    def n_state(self) -> int:
        return self.layout().n_state

    def state_layout(self):
        return self.layout().state_layout()

    def kernels(self) -> dict[str, Kernel]:
        return self.layout().kernels(mrac_init, mrac_sample, mrac_control, mrac_advance)

    def pack(self, h: float) -> np.ndarray:
        ead = math.exp(self.a_m * h)
        return self.layout().pack(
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


@dataclass(frozen=True)
class MRACTracker:
    """Lyapunov MRAC tracker (Ioannou & Sun 1996, sec. 6.3; Lavretsky & Wise 2013, ch. 9).

    Per axis, for agents affine in ``u``: reference model
    ``v_m' = a_m v_m + y*' - a_m y*``; control
    ``u = k_x v + k_r rbar - theta^T phi(q, v)`` with ``rbar = (y*' - a_m y*)/b_nom``
    and the stated regressor ``phi = (v|v|, sin(q) cos(v), 1, v)``; laws
    ``k_x' = -gamma v e``, ``k_r' = -gamma rbar e``, ``theta' = gamma phi e``,
    ``e = v - v_m``, with the sign of the input gain known (positive).  Gains start
    at the nominal model's matching values (``k_x = (a_m - a_nom)/b_nom``, ``k_r = 1``).
    The laws are integrated by one Euler step per ``h`` (stated; ``h`` small).

    MRAC is not defined for non-affine agents (:class:`~l1coord.models.agents.NonAffineAgent`):
    ``controller_for`` refuses them.
    """

    a_m: float = -10.0
    gamma: float = 10.0
    name = "mrac"

    def __post_init__(self):
        if finite_float("a_m", self.a_m) >= 0:
            raise ValidationError(describe("a_m", "a negative number (Hurwitz)", self.a_m))
        positive("gamma", self.gamma)

    def controller_for(self, agent) -> MRACVelocityController:
        agent = _agent(agent)
        if not agent.affine:
            raise ValidationError(
                describe(
                    "agent",
                    "an agent affine in u (MRAC needs a regressor form)",
                    type(agent).__name__,
                )
            )
        A_nom, B_nom = agent.nominal_model()
        return MRACVelocityController(
            a_m=self.a_m,
            b_nom=float(B_nom[0, 0]),
            a_nom=float(A_nom[0, 0]),
            gamma=self.gamma,
            dim=agent.dim,
        )


def tracker_names() -> tuple[str, ...]:
    """Names of the built-in trackers."""
    return ("l1", "nominal", "mrac")
