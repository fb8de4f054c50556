"""Robustness analysis of closed loops: time-delay and gain margins.

* :mod:`~l1coord.analysis.delay`: the time-delay margin of any single-plant loop by
  simulation with the engine's input delay line, against a stated criterion;
* :mod:`~l1coord.analysis.margins`: phase, gain and delay margins of linear loops
  broken at the plant input;
* :mod:`~l1coord.analysis.linearize`: a plant's linearisation at an operating point;
* :mod:`~l1coord.analysis.equivalent`: the fixed linear controller that chapter-2 L1
  tends to as ``T_s -> 0``, runnable in the engine and with a linear model;
* :mod:`~l1coord.analysis.framework_margin`: the time-delay margin of the chapter-5
  framework's tracking loops (every tracker-to-agent channel delayed);
* :mod:`~l1coord.analysis.scenario`: the delay margin of a registered scenario's loop.
"""

from .delay import (
    DelayCriterion,
    DelayMarginResult,
    margin_search,
    simulated_delay_margin,
    tracking_error,
)
from .equivalent import EquivalentLinearController, controller_state_space, equivalent_linear
from .framework_margin import framework_delay_margin, framework_tracking_error
from .linearize import equilibrium_input, linearize
from .margins import Margins, loop_at_a_time_margins, loop_margins, loop_transfer, margins
from .scenario import LOOPS, ScenarioLoop, scenario_delay_margin, scenario_loop

__all__ = [
    "DelayCriterion",
    "DelayMarginResult",
    "margin_search",
    "simulated_delay_margin",
    "tracking_error",
    "framework_delay_margin",
    "framework_tracking_error",
    "EquivalentLinearController",
    "controller_state_space",
    "equivalent_linear",
    "equilibrium_input",
    "linearize",
    "Margins",
    "loop_at_a_time_margins",
    "loop_margins",
    "loop_transfer",
    "margins",
    "LOOPS",
    "ScenarioLoop",
    "scenario_delay_margin",
    "scenario_loop",
]
