"""The chapter-5 coordination framework: ideal network plus one tracker per real agent."""

from .core import Framework, FrameworkResult, simulate_framework
from .trackers import (
    L1Tracker,
    MRACTracker,
    MRACVelocityController,
    NominalTracker,
)

__all__ = [
    "Framework",
    "FrameworkResult",
    "simulate_framework",
    "L1Tracker",
    "NominalTracker",
    "MRACTracker",
    "MRACVelocityController",
]
