"""Chapter 3: eigenvalue assignment for LTV systems with disturbances.

Implements the construction of the dissertation's chapter 3 (J. Luo, 2013) after Valasek &
Olgac (1995): the plant ``x' = A(t) x + B(t) u + d(t)`` (:class:`LTVPlant`, exact SymPy or
stated numerical derivatives), the time-varying Frobenius transformation, Ackermann-type gain
and disturbance cancellation (:class:`LTVDesign`), practical tracking for slowly varying
systems (:class:`TrackingDesign`, our choice), the adaptive disturbance estimator
(:class:`DisturbanceEstimator`), tables and kernels for compiled simulation and a SciPy
reference simulation (:mod:`l1coord.ltv.simulate`), and the documented examples
(:mod:`l1coord.ltv.examples`), and the plant and controller for the compiled engine
(:mod:`l1coord.ltv.engine`).
"""

from . import engine, examples
from .canonical import (CanonicalData, DesiredPolynomial, LTVDesign, block_companion,
                        controllability_indices, frozen_time_gain)
from .engine import (LTVController, LTVEnginePlant, build_controller,
                     closed_loop_coefficients)
from .estimator import DisturbanceEstimator, estimator_advance, estimator_sample
from .plant import LTVPlant, NumericalDifferentiation, SymbolicDerivatives
from .simulate import (GainTable, ReferenceResult, frozen_time_table, simulate_reference,
                       table_control, table_row, tabulate)
from .tracking import TrackingBound, TrackingDesign, reference_values

__all__ = [
    "LTVPlant",
    "NumericalDifferentiation",
    "SymbolicDerivatives",
    "DesiredPolynomial",
    "CanonicalData",
    "LTVDesign",
    "block_companion",
    "controllability_indices",
    "frozen_time_gain",
    "TrackingDesign",
    "TrackingBound",
    "reference_values",
    "DisturbanceEstimator",
    "estimator_sample",
    "estimator_advance",
    "GainTable",
    "tabulate",
    "frozen_time_table",
    "table_row",
    "table_control",
    "ReferenceResult",
    "simulate_reference",
    "LTVEnginePlant",
    "LTVController",
    "build_controller",
    "closed_loop_coefficients",
    "engine",
    "examples",
]
