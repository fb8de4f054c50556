"""Metrics of tracking and coordination; each documents its formula and source."""

from .coordination import (
    cohesion_radius,
    consensus_disagreement,
    deviation_energy,
    formation_error,
    hamiltonian,
    leader_tracking_error,
    min_distance,
    relative_connectivity,
    velocity_mismatch,
)
from .tracking import (
    control_effort,
    control_range,
    error_after,
    high_frequency_content,
    max_abs_error,
    peak_abs,
    signal_range,
)

__all__ = [
    "cohesion_radius",
    "consensus_disagreement",
    "control_effort",
    "control_range",
    "deviation_energy",
    "error_after",
    "formation_error",
    "hamiltonian",
    "high_frequency_content",
    "leader_tracking_error",
    "max_abs_error",
    "min_distance",
    "peak_abs",
    "relative_connectivity",
    "signal_range",
    "velocity_mismatch",
]
