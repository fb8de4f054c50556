"""Named, runnable scenarios and their explicit registry.

Every scenario of the dissertation is registered here, explicitly, in chapter
order, by the module and name of its spec; nothing registers itself by walking
folders.  A scenario's module is imported when the scenario is first looked up
(:func:`get`), so running one scenario imports only what that one needs.
"""

from .outputs import write_outputs
from .spec import (
    Param,
    ScenarioOutcome,
    ScenarioSpec,
    UncertainParameter,
    declare,
    get,
    ids,
    make,
    register,
    run,
)

# (id, module, spec) in chapter order; a scenario's module is imported when it is first looked up
for _id, _module, _name in (
    ("ch2-mimo", "ch2", "CH2_MIMO"),
    ("ch3-ltv-stabilize", "ch3", "CH3_STABILIZE"),
    ("ch3-ltv-track", "ch3", "CH3_TRACK"),
    ("ch3-ltv-estimate", "ch3", "CH3_ESTIMATE"),
    ("l1-state-feedback", "l1_state_feedback", "L1_STATE_FEEDBACK"),
    ("l1-delay-margin", "delay_margin", "L1_DELAY_MARGIN"),
    ("flocking-ideal", "ideal", "FLOCKING_IDEAL"),
    ("flocking-obstacles", "ideal", "FLOCKING_OBSTACLES"),
    ("consensus-ideal", "ideal", "CONSENSUS_IDEAL"),
    ("leader-ideal", "ideal", "LEADER_IDEAL"),
    ("formation-ideal", "ideal", "FORMATION_IDEAL"),
    ("ch4-two-agent", "ch4", "CH4_TWO_AGENT"),
    ("ch6-flocking-fixed", "ch6", "CH6_FIXED"),
    ("ch6-flocking-switching", "ch6", "CH6_SWITCHING"),
    ("ch6-flocking-large", "ch6", "CH6_LARGE"),
    ("ch6-flocking-huge", "ch6", "CH6_HUGE"),
    ("ch7-consensus", "ch7", "CH7_CONSENSUS"),
    ("ch7-leader", "ch7", "CH7_LEADER"),
    ("ch8-formation", "ch8", "CH8_FORMATION"),
    ("ch7-consensus-network", "network_study", "CH7_CONSENSUS_NETWORK"),
    ("ch6-flocking-network", "network_study", "CH6_FLOCKING_NETWORK"),
):
    declare(_id, f"{__name__}.{_module}", _name)
del _id, _module, _name

__all__ = [
    "Param",
    "ScenarioOutcome",
    "ScenarioSpec",
    "UncertainParameter",
    "declare",
    "get",
    "ids",
    "make",
    "register",
    "run",
    "write_outputs",
]
