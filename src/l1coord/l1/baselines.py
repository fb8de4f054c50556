"""Baseline controllers to compare L1 adaptive control against: nominal control and MRAC.

They follow the controller protocol of the engine (``T_s``, ``n_inputs``,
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
* :class:`MRACVelocityController` -- per-axis MRAC of an agent's velocity for a
  trajectory reference, the MRAC tracker of the chapter-5 framework.

The nominal controller is in :mod:`l1coord.l1.nominal`, the MRAC controllers in
:mod:`l1coord.l1.mrac`; every name is importable from here.
"""

from __future__ import annotations

from .mrac import (
    AXIS_MRAC_LAYOUT,
    MRAC_LAYOUT,
    N_REGRESSORS,
    MRACController,
    MRACVelocityController,
)
from .nominal import (
    NOMINAL_LAYOUT,
    NominalController,
    nominal_output_feedback,
    nominal_state_feedback,
)

__all__ = [
    "NominalController",
    "MRACController",
    "MRACVelocityController",
    "NOMINAL_LAYOUT",
    "MRAC_LAYOUT",
    "AXIS_MRAC_LAYOUT",
    "N_REGRESSORS",
    "nominal_state_feedback",
    "nominal_output_feedback",
]
