"""The non-affine MIMO plant of section 2.4 (scenario ``ch2-mimo``).

.. math::

    x_1' &= \\frac{1 - e^{x_1}}{1 + e^{x_1}} + (c_1 + \\cos(x_1 u_1)) u_1 + c_2 \\\\
    x_2' &= c_3 u_2 + 0.1 e^{-3t} \\\\
    x_3' &= (-2 + \\sin(x_1 x_4)) x_3 + x_1 u_1 \\\\
    x_4' &= c_4 u_2 - \\sin(x_4) e^{-x_3^2}

with measured output ``y = (x1, x2)`` and unmeasured internal states
``z = (x3, x4)``.  The dissertation's values are ``c1 = 5``, ``c2 = 0.1``,
``c3 = 0.3``, ``c4 = 0.5`` and ``x(0) = 0``; they are the uncertain parameters
of the scenario's Monte Carlo studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_vector, finite_float
from ..sim.codegen import Kernel
from .base import SelectedOutputPlant

__all__ = ["Ch2MimoPlant", "ch2_derivative"]


def ch2_derivative(t, x, u, p, dx):
    """Kernel of the section-2.4 plant; ``p = (c1, c2, c3, c4)``."""
    x1 = x[0]
    x3 = x[2]
    x4 = x[3]
    u1 = u[0]
    u2 = u[1]
    # (1 - e^x1)/(1 + e^x1) = -tanh(x1/2), which does not overflow for large |x1|
    dx[0] = -math.tanh(0.5 * x1) + (p[0] + math.cos(x1 * u1)) * u1 + p[1]
    dx[1] = p[2] * u2 + 0.1 * math.exp(-3.0 * t)
    dx[2] = (-2.0 + math.sin(x1 * x4)) * x3 + x1 * u1
    dx[3] = p[3] * u2 - math.sin(x4) * math.exp(-x3 * x3)


@dataclass(frozen=True, eq=False)
class Ch2MimoPlant(SelectedOutputPlant):
    """Section 2.4's non-affine MIMO plant (equations above).

    Parameters
    ----------
    c1 : float
        Input-gain coefficient of ``u1`` in ``x1'`` (5 in the dissertation).
    c2 : float
        Constant disturbance in ``x1'`` (0.1).
    c3 : float
        Input gain of ``u2`` in ``x2'`` (0.3).
    c4 : float
        Input gain of ``u2`` in the internal state ``x4'`` (0.5).
    x0 : array_like, shape (4,)
        Initial state (zero).
    """

    c1: float = 5.0
    c2: float = 0.1
    c3: float = 0.3
    c4: float = 0.5
    x0: np.ndarray = field(default_factory=lambda: np.zeros(4))
    name: str = "ch2-mimo plant"

    n_states = 4
    n_inputs = 2
    n_outputs = 2
    output_index = (0, 1)

    def __post_init__(self):
        for key in ("c1", "c2", "c3", "c4"):
            object.__setattr__(self, key, finite_float(key, getattr(self, key)))
        object.__setattr__(self, "x0", as_vector("x0", self.x0, 4))

    @property
    def params(self) -> np.ndarray:
        return np.array([self.c1, self.c2, self.c3, self.c4])

    def derivative_kernel(self) -> Kernel:
        return Kernel(ch2_derivative, role="plant derivative")
