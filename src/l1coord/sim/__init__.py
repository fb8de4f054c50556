"""The compiled hybrid-simulation engine."""

from .._budget import MemoryBudgetError
from .codegen import Kernel, compile_loop
from .engine import METHODS, build_loop, simulate, simulate_batch
from .result import SimulationResult, Status

__all__ = [
    "MemoryBudgetError",
    "Kernel",
    "compile_loop",
    "METHODS",
    "build_loop",
    "simulate",
    "simulate_batch",
    "SimulationResult",
    "Status",
]
