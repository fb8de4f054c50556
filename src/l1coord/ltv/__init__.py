"""Chapter 3: eigenvalue assignment for LTV systems with disturbances.

Implements chapter 3 of the dissertation (J. Luo, 2013) as its table of contents lays it
out: the eigenvalue assignment formula (section 3.2), stabilization (3.2.1), tracking for
slowly varying systems (3.2.2) and adaptive estimation of unknown disturbances (3.3).  The
construction is a reconstruction from the chapter's introduction (section 3.1) and the method
it builds on, Valasek & Olgac (1995); it is not a transcription of the printed sections 3.2-3.3.
It provides the plant ``x' = A(t) x + B(t) u + d(t)`` (:class:`LTVPlant`, exact SymPy or
stated numerical derivatives), the time-varying Frobenius transformation, Ackermann-type gain
and disturbance cancellation (:class:`LTVDesign`), practical tracking for slowly varying
systems (:class:`TrackingDesign`, our choice), the adaptive disturbance estimator
(:class:`DisturbanceEstimator`, with the exact identity its estimate obeys and its error
bound), tables and kernels for compiled simulation and a SciPy
reference simulation (:mod:`l1coord.ltv.simulate`), and the documented examples
(:mod:`l1coord.ltv.examples`), and the plant and controller for the compiled engine
(:mod:`l1coord.ltv.engine`: plant :mod:`~l1coord.ltv.engine_plant`, controller
:mod:`~l1coord.ltv.controller`, SymPy code generation :mod:`~l1coord.ltv.sympy_source`).
"""

from . import engine, examples
from .canonical import (
    CanonicalData,
    DesiredPolynomial,
    LTVDesign,
    block_companion,
    controllability_indices,
    frozen_time_gain,
)
from .engine import LTVController, LTVEnginePlant, build_controller, closed_loop_coefficients
from .estimator import (
    DisturbanceEstimator,
    estimate_error_bound,
    estimate_identity,
    estimator_advance,
    estimator_sample,
)
from .plant import LTVPlant, NumericalDifferentiation, SymbolicDerivatives
from .simulate import (
    GainTable,
    ReferenceResult,
    frozen_time_table,
    simulate_reference,
    table_control,
    table_row,
    tabulate,
)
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
    "estimate_identity",
    "estimate_error_bound",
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
