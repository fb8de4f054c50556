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
  velocity dynamics are affine in ``u`` (it is not defined for non-affine agents):
  :class:`~l1coord.l1.baselines.MRACVelocityController` on each axis.

Trackers receive the measurement ``y = (v, q)`` (the velocity first; the position
of known kinematics second) and the reference ``[y*, y*']``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import finite_float, positive
from ..errors import ParameterTypeError, ValidationError, describe
from ..l1 import L1OutputFeedback, NominalController
from ..l1.baselines import N_REGRESSORS, MRACVelocityController
from ..models.agents import AbstractAgent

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
