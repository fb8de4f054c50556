"""Trackers of the chapter-5 framework: one per real agent, pluggable.

A tracker design builds, for each agent, a controller of the engine's protocol
(docs/kernels.md) whose reference input is the tracking reference
``[y*, y*']`` with ``y* = p^id + K_q (q^id - q)`` (SPEC section 5):

* :class:`L1Tracker` -- the chapter-2 L1 output-feedback controller with
  ``k_g r := y*' - A_m y*`` (the default tracker);
* :class:`NominalTracker` -- the nominal baseline: feedback linearisation of the
  agent's stated nominal model ``v' = A_nom v + B_nom u`` with the same target
  dynamics, ``u = B_nom^-1 (y*' + A_m (v - y*) - A_nom v)``; no adaptation.
  With ``y* = p^id + K_q (q^id - q)`` this is PD feedback on the tracking error
  (position gain through ``K_q``, velocity gain through ``A_m``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_square, check_hurwitz, finite_float, positive
from ..errors import ParameterTypeError, ValidationError, describe
from ..l1 import L1OutputFeedback
from ..models.agents import AbstractAgent
from ..sim.codegen import Kernel

__all__ = ["L1Tracker", "NominalTracker", "NominalVelocityController", "tracker_names"]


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
                raise ValidationError(describe(key, "a negative number (Hurwitz)",
                                               getattr(self, key)))
        positive("k", self.k)
        positive("T_s", self.T_s)

    def controller_for(self, agent) -> L1OutputFeedback:
        agent = _agent(agent)
        d = agent.dim
        _, B_nom = agent.nominal_model()
        return L1OutputFeedback(A_m=self.a_m * np.eye(d), B_m=B_nom, W=self.w * np.eye(d),
                                k=self.k, T_s=self.T_s, reference_input="trajectory")


def nominal_init(t, y, ref, pc, cs):
    """No internal state; ``cs`` keeps ``y*`` for the record."""
    d = int(pc[0])
    for i in range(d):
        cs[i] = ref[i]


def nominal_sample(t, y, ref, pc, cs):
    """No adaptation."""
    return


def nominal_control(t, y, ref, pc, cs, u):
    """``u = B_nom^-1 (y*' + A_m (v - y*) - A_nom v)``; ``pc = (d, A_m, A_nom, B_nom^-1)``."""
    d = int(pc[0])
    oa = 1
    on = oa + d * d
    ob = on + d * d
    for i in range(d):
        s = ref[d + i]
        for j in range(d):
            s += pc[oa + i * d + j] * (y[j] - ref[j]) - pc[on + i * d + j] * y[j]
        cs[d + i] = s
        cs[i] = ref[i]
    for i in range(d):
        acc = 0.0
        for j in range(d):
            acc += pc[ob + i * d + j] * cs[d + j]
        u[i] = acc


def nominal_advance(t, y, ref, u, pc, cs):
    """Nothing to advance."""
    return


@dataclass(frozen=True, eq=False)
class NominalVelocityController:
    """Fixed-gain controller from a stated nominal model (see :class:`NominalTracker`)."""

    A_m: np.ndarray
    A_nom: np.ndarray
    B_nom: np.ndarray
    T_s = None  # no adaptation: nothing is sampled

    def __post_init__(self):
        A_m = as_square("A_m", self.A_m)
        check_hurwitz("A_m", A_m)
        d = A_m.shape[0]
        object.__setattr__(self, "A_m", A_m)
        object.__setattr__(self, "A_nom", as_square("A_nom", self.A_nom, d))
        B = as_square("B_nom", self.B_nom, d)
        if abs(np.linalg.det(B)) < 1e-12:
            raise ValidationError(describe("B_nom", "a nonsingular matrix", B.tolist()))
        object.__setattr__(self, "B_nom", B)

    @property
    def n_inputs(self) -> int:
        return self.A_m.shape[0]

    n_outputs = n_inputs

    @property
    def n_ref(self) -> int:
        return 2 * self.n_inputs

    @property
    def n_state(self) -> int:
        return 2 * self.n_inputs

    def state_layout(self):
        d = self.n_inputs
        return {"y_star": (0, d, "axis"), "v_dot_target": (d, 2 * d, "axis")}

    def kernels(self) -> dict[str, Kernel]:
        return {"ctrl_init": Kernel(nominal_init, role="nominal init"),
                "ctrl_sample": Kernel(nominal_sample, role="nominal sample"),
                "ctrl_control": Kernel(nominal_control, role="nominal control"),
                "ctrl_advance": Kernel(nominal_advance, role="nominal advance")}

    def pack(self, h: float) -> np.ndarray:
        return np.concatenate([[self.n_inputs], self.A_m.ravel(), self.A_nom.ravel(),
                               np.linalg.inv(self.B_nom).ravel()])


@dataclass(frozen=True)
class NominalTracker:
    """The nominal baseline tracker: ``A_m = a_m I`` target dynamics on each agent's
    stated nominal model, no adaptation (SPEC section 3)."""

    a_m: float = -10.0
    name = "nominal"

    def __post_init__(self):
        if finite_float("a_m", self.a_m) >= 0:
            raise ValidationError(describe("a_m", "a negative number (Hurwitz)", self.a_m))

    def controller_for(self, agent) -> NominalVelocityController:
        agent = _agent(agent)
        A_nom, B_nom = agent.nominal_model()
        return NominalVelocityController(A_m=self.a_m * np.eye(agent.dim), A_nom=A_nom,
                                         B_nom=B_nom)


def tracker_names() -> tuple[str, ...]:
    """Names of the built-in trackers."""
    return ("l1", "nominal", "mrac")
