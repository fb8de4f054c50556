r"""LTV examples with sinusoidal coefficients and disturbances (our choice).

These examples are **our choice**, not the plants of the dissertation's simulations
(section 3.2.3), which this library does not reproduce.  They are made to exercise the
construction: time-varying ``A`` *and* ``B``, an
open-loop unstable frozen-time plant, a biased sinusoidal disturbance, and a uniformly
nonsingular controllability matrix.  One coefficient follows ``a(t) = 1 + a1 sin(omega t)``
and every coefficient varies at the rate ``omega`` (``omega = 0`` gives an LTI plant), which
is what the tracking study varies.  The scenarios ``ch3-ltv-stabilize``, ``ch3-ltv-track`` and
``ch3-ltv-estimate`` use :func:`two_state` and :func:`three_state`; :func:`two_input` is a
MIMO example (controllability indices ``(2, 1)``) and :func:`markus_yamabe` the classical case
where frozen-time pole placement fails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from .._validate import as_array, as_vector, finite_float, positive
from ..errors import ParameterTypeError, describe
from .canonical import DesiredPolynomial, LTVDesign
from .estimator import DisturbanceEstimator
from .plant import LTVPlant

__all__ = ["LTVExample", "two_state", "three_state", "two_input", "markus_yamabe"]

_t = sympy.Symbol("t", real=True)


@dataclass(frozen=True, eq=False)
class LTVExample:
    """A documented LTV example: plant, desired polynomials, output, initial state, horizon.

    Attributes
    ----------
    name : str
    plant : LTVPlant
    polynomials : tuple of DesiredPolynomial
    output : (m, n) array
        Output matrix ``C`` for tracking.
    x0 : (n,) array
    horizon : (t0, t1)
    A_s : (n, n) array
        Predictor matrix of the default estimator.
    T_s : float
        Default adaptation period.
    description : str
    """

    name: str
    plant: LTVPlant
    polynomials: tuple
    output: np.ndarray
    x0: np.ndarray
    horizon: tuple
    A_s: np.ndarray
    T_s: float
    description: str

    def __post_init__(self):
        if not isinstance(self.plant, LTVPlant):
            raise ParameterTypeError(describe("plant", "an LTVPlant", self.plant))
        n = self.plant.n_states
        object.__setattr__(
            self,
            "output",
            as_array("output", np.atleast_2d(self.output), shape=(self.plant.n_inputs, n)),
        )
        object.__setattr__(self, "x0", as_vector("x0", self.x0, n))
        object.__setattr__(self, "A_s", as_array("A_s", self.A_s, shape=(n, n)))
        object.__setattr__(self, "T_s", positive("T_s", self.T_s))
        object.__setattr__(self, "polynomials", tuple(self.polynomials))

    def design(self, *, check_points: int = 201) -> LTVDesign:
        """The :class:`~l1coord.ltv.canonical.LTVDesign` of this example over its horizon."""
        return LTVDesign(
            self.plant, self.polynomials, horizon=self.horizon, check_points=check_points
        )

    def estimator(
        self, *, T_s: float | None = None, filter_bandwidth: float = 20.0
    ) -> DisturbanceEstimator:
        """Default estimator: ``A_s``, ``T_s``, filter of order ``max index`` (= n for SISO)."""
        order = max(p.degree for p in self.polynomials)
        return DisturbanceEstimator(
            self.A_s,
            self.T_s if T_s is None else T_s,
            filter_bandwidth=filter_bandwidth,
            filter_order=order,
        )


def _rate(omega, amplitude):
    # rational=True: always a Rational (never a surd guessed from a float), so the structure
    # of the expressions, and the compiled plant kernel, do not depend on the values
    w = sympy.nsimplify(finite_float("omega", omega), rational=True)
    a1 = sympy.nsimplify(finite_float("amplitude", amplitude), rational=True)
    return w, a1


def _scale(value):
    return sympy.nsimplify(finite_float("disturbance_scale", value), rational=True)


def two_state(
    omega: float = 1.0,
    amplitude: float = 0.5,
    *,
    disturbance: bool = True,
    disturbance_scale: float = 1.0,
) -> LTVExample:
    r"""Two states, one input (our choice).

    ``A(t) = [[-0.5 + 0.3 sin wt, 1 + 0.4 cos wt], [a(t), 0.2 cos wt]]``, ``a(t) = 1 + a1 sin wt``,
    ``b(t) = [0, 1 + 0.2 sin wt]``, ``d(t) = [0.1 sin 2t, 0.5 + 0.3 cos 1.5t]``; frozen-time
    unstable (``det A < 0`` at ``w = 0``); ``det Q = -(1 + 0.4 cos wt) b_2^2`` never vanishes.
    ``disturbance_scale`` multiplies ``d``.
    Desired roots ``-2, -3``; output ``y = x_1``.
    """
    w, a1 = _rate(omega, amplitude)
    s, c = sympy.sin(w * _t), sympy.cos(w * _t)
    A = [
        [-sympy.Rational(1, 2) + sympy.Rational(3, 10) * s, 1 + sympy.Rational(2, 5) * c],
        [1 + a1 * s, sympy.Rational(1, 5) * c],
    ]
    B = [0, 1 + sympy.Rational(1, 5) * s]
    k = _scale(disturbance_scale)
    d = [
        k * sympy.Rational(1, 10) * sympy.sin(2 * _t),
        k * (sympy.Rational(1, 2) + sympy.Rational(3, 10) * sympy.cos(sympy.Rational(3, 2) * _t)),
    ]
    plant = LTVPlant.from_sympy(A, B, d if disturbance else None, t=_t)
    return LTVExample(
        "two_state",
        plant,
        (DesiredPolynomial.from_roots([-2.0, -3.0]),),
        output=[[1.0, 0.0]],
        x0=[1.0, -0.5],
        horizon=(0.0, 10.0),
        A_s=-10.0 * np.eye(2),
        T_s=0.01,
        description="2-state LTV plant with sinusoidal coefficients (our choice)",
    )


def three_state(
    omega: float = 1.0,
    amplitude: float = 0.5,
    *,
    disturbance: bool = True,
    disturbance_scale: float = 1.0,
) -> LTVExample:
    r"""Three states, one input (our choice).

    ``A(t) = [[-0.5 + 0.2 sin wt, 1 + 0.3 sin wt, 0], [0, -0.3 cos wt, 1],
    [a(t), -1 + 0.2 cos wt, 0.5 cos wt]]``, ``a(t) = 1 + a1 sin wt``,
    ``b(t) = [0, 0, 1 + 0.2 cos wt]``, ``d(t) = [0.1 sin 2t, 0, 0.4 + 0.3 cos 1.5t]``.
    Desired roots ``-2, -3, -4``; output ``y = x_1``; ``disturbance_scale`` multiplies ``d``.
    """
    w, a1 = _rate(omega, amplitude)
    s, c = sympy.sin(w * _t), sympy.cos(w * _t)
    r = sympy.Rational
    A = [
        [-r(1, 2) + r(1, 5) * s, 1 + r(3, 10) * s, 0],
        [0, -r(3, 10) * c, 1],
        [1 + a1 * s, -1 + r(1, 5) * c, r(1, 2) * c],
    ]
    B = [0, 0, 1 + r(1, 5) * c]
    k = _scale(disturbance_scale)
    d = [k * r(1, 10) * sympy.sin(2 * _t), 0, k * (r(2, 5) + r(3, 10) * sympy.cos(r(3, 2) * _t))]
    plant = LTVPlant.from_sympy(A, B, d if disturbance else None, t=_t)
    return LTVExample(
        "three_state",
        plant,
        (DesiredPolynomial.from_roots([-2.0, -3.0, -4.0]),),
        output=[[1.0, 0.0, 0.0]],
        x0=[1.0, -0.5, 0.5],
        horizon=(0.0, 10.0),
        A_s=-10.0 * np.eye(3),
        T_s=0.01,
        description="3-state LTV plant with sinusoidal coefficients (our choice)",
    )


def two_input(
    omega: float = 1.0, amplitude: float = 0.5, *, disturbance: bool = True
) -> LTVExample:
    r"""Three states, two inputs, controllability indices ``(2, 1)`` (our choice).

    ``A(t) = [[0, 1 + 0.3 sin wt, 0], [a(t), -0.2 cos wt, 0.5], [0.3 sin wt, 0, -0.5]]``,
    ``B(t) = [[0, 0], [1 + 0.2 sin wt, 0.3 cos wt], [0, 1]]``,
    ``d(t) = [0, 0.3 sin t, 0.2 cos 2t]``; desired roots ``(-2, -3)`` and ``(-4)``;
    outputs ``y = (x_1, x_3)``.
    """
    w, a1 = _rate(omega, amplitude)
    s, c = sympy.sin(w * _t), sympy.cos(w * _t)
    r = sympy.Rational
    A = [[0, 1 + r(3, 10) * s, 0], [1 + a1 * s, -r(1, 5) * c, r(1, 2)], [r(3, 10) * s, 0, -r(1, 2)]]
    B = [[0, 0], [1 + r(1, 5) * s, r(3, 10) * c], [0, 1]]
    d = [0, r(3, 10) * sympy.sin(_t), r(1, 5) * sympy.cos(2 * _t)]
    plant = LTVPlant.from_sympy(A, B, d if disturbance else None, t=_t)
    polys = (DesiredPolynomial.from_roots([-2.0, -3.0]), DesiredPolynomial.from_roots([-4.0]))
    return LTVExample(
        "two_input",
        plant,
        polys,
        output=[[1.0, 0, 0], [0, 0, 1.0]],
        x0=[1.0, -0.5, 0.5],
        horizon=(0.0, 10.0),
        A_s=-10.0 * np.eye(3),
        T_s=0.01,
        description="3-state, 2-input LTV plant (our choice)",
    )


def markus_yamabe() -> LTVExample:
    r"""Frozen-time pole placement fails, the LTV design does not (Markus & Yamabe 1960).

    ``A(t) = [[-1 + 1.5 cos^2 t, 1 - 1.5 sin t cos t], [-1 - 1.5 sin t cos t, -1 + 1.5 sin^2 t]]``
    has the constant characteristic polynomial ``s^2 + 0.5 s + 0.5`` (roots
    ``-0.25 +- 0.661i``) at every frozen ``t``, yet ``x' = A(t) x`` has the solution
    ``e^(t/2) (cos t, -sin t)``.  With ``b = (0, 1)`` and the desired polynomial
    ``s^2 + 0.5 s + 0.5``, Ackermann's frozen-time gain is zero (``p(A(t)) = 0`` by
    Cayley-Hamilton), so the frozen-time design leaves this unstable loop, while the LTV
    design makes the loop exactly ``z' = companion(p) z`` and stable
    (``det Q = -(1 - 0.75 sin 2t)``, ``|det Q| >= 0.25``).
    """
    s, c = sympy.sin(_t), sympy.cos(_t)
    r = sympy.Rational
    A = [[-1 + r(3, 2) * c**2, 1 - r(3, 2) * s * c], [-1 - r(3, 2) * s * c, -1 + r(3, 2) * s**2]]
    plant = LTVPlant.from_sympy(A, [0, 1], None, t=_t)
    return LTVExample(
        "markus_yamabe",
        plant,
        (DesiredPolynomial([1.0, 0.5, 0.5]),),
        output=[[1.0, 0.0]],
        x0=[1.0, 0.0],
        horizon=(0.0, 10.0),
        A_s=-10.0 * np.eye(2),
        T_s=0.01,
        description="frozen-time stable at every t, time-varying unstable",
    )
