"""The compiled hybrid-simulation engine."""

from .codegen import Kernel, compile_loop
from .engine import METHODS, build_loop, simulate
from .result import SimulationResult, Status

__all__ = ["Kernel", "compile_loop", "METHODS", "build_loop", "simulate", "SimulationResult",
           "Status"]
