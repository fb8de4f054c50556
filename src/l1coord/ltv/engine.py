r"""Chapter 3 on the compiled engine: an LTV plant and the time-varying state-feedback controller.

:class:`LTVEnginePlant` presents an :class:`~l1coord.ltv.plant.LTVPlant`
``x' = A(t) x + B(t) u + s d(t)`` to :func:`l1coord.sim.simulate`, every state measured
(``output_index = (0, .., n-1)``); the switch ``s`` in {0, 1} (``disturbance=``) is a
parameter, so runs "with" and "without the disturbance term" are one compiled loop.

* **SymPy path** (``from_sympy`` plants): the kernel source is generated from the expressions,
  element by element into ``dx`` (:func:`sympy.printing.pycode`, ``math`` module, common
  subexpressions shared).  Every number in the expressions except exponents is *lifted* into
  the parameter vector, so examples that differ only in their coefficients (another rate
  ``omega``, amplitude or disturbance scale) share one compiled loop; a coefficient that
  becomes exactly 0 or 1 changes the expression's structure and compiles another loop.
* **Callables path**: ``A``, ``B``, ``d`` and their first derivatives are tabulated on a
  uniform grid of step ``dt`` and the kernel evaluates the cubic Hermite interpolant, whose
  error is at most ``dt^4/384 max|f''''|`` per entry (plus the error of the stated numerical
  first derivative, :class:`~l1coord.ltv.plant.NumericalDifferentiation`).  Outside the grid
  the interpolant is clamped to the end values, so the grid must cover the run.

:class:`LTVController` implements the engine's controller protocol for one packed
:class:`~l1coord.ltv.simulate.GainTable`:

    ``u = -K(t) x + F(t) r + u_d(t) - sum_a G_a(t) eta_a``,

with ``K, F, u_d, G`` interpolated linearly from the table
(:func:`~l1coord.ltv.simulate.table_control`) and
``eta_a`` the filtered derivatives of the adaptive estimate (mode ``"estimate"``).  The
variants (:func:`build_controller`): ``"cancel"`` (known ``d``), ``"no_cancellation"``,
``"estimate"``, ``"frozen"`` (frozen-time pole placement) and ``"track"`` (reference gain
``F``, with cancellation).

Estimator timing.  The piecewise-constant law runs in ``ctrl_sample`` at ``t = i T_s``:
``d_hat = -Phi_s(T_s)^-1 e^(A_s T_s) (xhat - x)``.  The derivative filter is stepped exactly
(zero-order hold of the held ``d_hat``).  The predictor
``xhat' = A_s xhat + g(t) + d_hat`` with ``g = A(t) x + B(t) u - A_s x`` is stepped with a
first-order hold of ``g`` over each step ``[t_k, t_k + h]``:

    ``xhat_(k+1) = e^(A_s h) xhat_k + Phi_s(h) (g_k + d_hat) + Gamma_1(h) (g_(k+1) - g_k)/h``,
    ``Gamma_1(h) = integral_0^h e^(A_s (h - s)) s ds``,

exact for ``g`` linear in time on the step (local error ``O(h^3 max|g''|)``).  ``g_(k+1)`` needs
the state at the end of the step, so ``ctrl_advance`` adds every term except the last and the
next ``ctrl_sample`` / ``ctrl_control`` (which see ``x_(k+1)``) complete it.  ``A`` and ``B``
of ``g`` come from the table (linear interpolation; exact at table nodes).
"""

from __future__ import annotations

from .controller import (
    LAYOUT,
    VARIANTS,
    LTVController,
    build_controller,
    closed_loop_coefficients,
    foh_matrices,
    ltv_advance,
    ltv_control,
    ltv_init,
    ltv_sample,
)
from .engine_plant import LTVEnginePlant, ltv_hermite_derivative

__all__ = [
    "LTVEnginePlant",
    "ltv_hermite_derivative",
    "LTVController",
    "LAYOUT",
    "build_controller",
    "VARIANTS",
    "foh_matrices",
    "ltv_init",
    "ltv_sample",
    "ltv_control",
    "ltv_advance",
    "closed_loop_coefficients",
]
