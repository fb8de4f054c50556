r"""Scenarios of chapter 3: eigenvalue assignment for LTV plants with disturbances.

Each in its own module (:mod:`~l1coord.scenarios.ch3_stabilize`,
:mod:`~l1coord.scenarios.ch3_track`, :mod:`~l1coord.scenarios.ch3_estimate`, on the
machinery of :mod:`~l1coord.scenarios.ch3_common`); all three run on the compiled engine
(:mod:`l1coord.ltv.engine`) with the examples of
:mod:`l1coord.ltv.examples`, which are **our choice** (not the plants of the dissertation's
section 3.2.3): the 2-state plant :func:`~l1coord.ltv.examples.two_state` and the
3-state plant :func:`~l1coord.ltv.examples.three_state`, one coefficient
``a(t) = 1 + a1 sin(omega t)`` and every coefficient varying at the rate ``omega``, and a
biased sinusoidal disturbance.

* ``ch3-ltv-stabilize``: the time-varying Ackermann gain with cancellation of the known ``d``
  (case ``ltv``) against no cancellation (``no_cancellation``) and frozen-time pole placement
  (``frozen``); plus the Markus-Yamabe counterexample
  (:func:`~l1coord.ltv.examples.markus_yamabe`), where frozen-time placement leaves an
  unstable loop (``|x(t)| = e^(t/2)`` exactly) and the LTV design is stable.
* ``ch3-ltv-track``: the practical tracking design (frozen-time DC-gain feed-forward, our
  choice) with and without cancellation, and a sweep of the rate ``omega`` showing that the
  tracking error grows with the rate of variation, against the stated bound.
* ``ch3-ltv-estimate``: cancellation of the adaptive estimate (piecewise-constant law) against
  the known ``d`` and against no estimator; the estimate obeys the exact identity
  ``d_hat_(i+1) = Phi_s^-1 e^(A_s T_s) integral_0^T_s e^(A_s (T_s - s)) d(i T_s + s) ds``.
"""

from __future__ import annotations

from ..ltv.estimator import estimate_error_bound as estimate_error_bound  # re-exported
from ..ltv.estimator import estimate_identity as estimate_identity  # re-exported
from .ch3_common import decay_rate
from .ch3_estimate import CH3_ESTIMATE
from .ch3_stabilize import CH3_STABILIZE
from .ch3_track import CH3_TRACK

__all__ = [
    "CH3_STABILIZE",
    "CH3_TRACK",
    "CH3_ESTIMATE",
    "decay_rate",
]
