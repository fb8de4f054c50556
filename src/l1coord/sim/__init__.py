"""The compiled hybrid-simulation engine."""

from .codegen import Kernel, compile_loop
from .engine import METHODS, build_loop, simulate, simulate_batch
from .result import SimulationResult, Status

__all__ = ["Kernel", "compile_loop", "METHODS", "build_loop", "simulate", "simulate_batch", "SimulationResult",
           "Status"]
