"""Named, runnable scenarios and their explicit registry.

Every scenario of the dissertation is registered here, explicitly, in chapter
order; nothing registers itself by walking folders.
"""

from .ch2 import CH2_MIMO
from .outputs import write_outputs
from .spec import (Param, ScenarioOutcome, ScenarioSpec, UncertainParameter, get, ids, make,
                   register, run)

register(CH2_MIMO)

__all__ = ["Param", "ScenarioOutcome", "ScenarioSpec", "UncertainParameter", "get", "ids",
           "make", "register", "run", "write_outputs"]
