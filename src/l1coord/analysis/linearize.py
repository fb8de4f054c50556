"""Linearisation of a plant at an operating point, for the margins of a loop."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_vector, positive
from ..errors import ValidationError, describe
from ..lti import StateSpace

if TYPE_CHECKING:
    from ..models.base import AbstractPlant

__all__ = ["linearize", "equilibrium_input"]


def linearize(
    plant: AbstractPlant, x: ArrayLike, u: ArrayLike, *, t: float = 0.0, step: float = 1e-6
) -> StateSpace:
    """``(A, B, C)`` of ``x' = f(t, x, u)`` at ``(x, u)`` by central differences.

    Parameters
    ----------
    plant : AbstractPlant
        A plant whose output selects states (``output_index``).
    x, u : array_like
        Operating point (an equilibrium for the margins to mean what they say).
    t : float
        Time at which ``f`` is evaluated.
    step : float
        Relative difference step (``step * max(1, |value|)``).

    Returns
    -------
    StateSpace
        From the plant input to the measured output.
    """
    n, m = plant.n_states, plant.n_inputs
    x = as_vector("x", x, n)
    u = as_vector("u", u, m)
    step = positive("step", step)
    idx = getattr(plant, "output_index", None)
    if idx is None:
        raise ValidationError(
            describe(
                "plant", "a plant whose output selects states (output_index)", type(plant).__name__
            )
        )
    A = np.empty((n, n))
    B = np.empty((n, m))
    for j in range(n):
        d = step * max(1.0, abs(x[j]))
        e = np.zeros(n)
        e[j] = d
        A[:, j] = (plant.derivative(t, x + e, u) - plant.derivative(t, x - e, u)) / (2 * d)
    for j in range(m):
        d = step * max(1.0, abs(u[j]))
        e = np.zeros(m)
        e[j] = d
        B[:, j] = (plant.derivative(t, x, u + e) - plant.derivative(t, x, u - e)) / (2 * d)
    C = np.zeros((len(idx), n))
    C[np.arange(len(idx)), list(idx)] = 1.0
    return StateSpace(A, B, C)


def equilibrium_input(
    plant: AbstractPlant, controller: Any, x: ArrayLike, *, t: float = 0.0
) -> tuple[np.ndarray, float]:
    """The control a static-gain controller gives at ``x`` with the reference at zero,
    and the residual ``|f(t, x, u)|`` (zero at an equilibrium of the closed loop).

    Accepts a :class:`l1coord.l1.baselines.NominalController`.
    """
    x = as_vector("x", x, plant.n_states)
    y = x[list(plant.output_index)]
    u = controller.K_x @ y + controller.u_0
    return u, float(np.abs(plant.derivative(t, x, u)).max())
