"""Named, runnable scenarios and their explicit registry.

Every scenario of the dissertation is registered here, explicitly, in chapter
order; nothing registers itself by walking folders.
"""

from .ch2 import CH2_MIMO
from .ch3 import CH3_ESTIMATE, CH3_STABILIZE, CH3_TRACK
from .ch4 import CH4_TWO_AGENT
from .ch6 import CH6_FIXED, CH6_SWITCHING
from .ch7 import CH7_CONSENSUS, CH7_LEADER
from .ch8 import CH8_FORMATION
from .delay_margin import L1_DELAY_MARGIN
from .ideal import (
    CONSENSUS_IDEAL,
    FLOCKING_IDEAL,
    FLOCKING_OBSTACLES,
    FORMATION_IDEAL,
    LEADER_IDEAL,
)
from .l1_state_feedback import L1_STATE_FEEDBACK
from .network_study import CH6_FLOCKING_NETWORK, CH7_CONSENSUS_NETWORK
from .outputs import write_outputs
from .spec import (
    Param,
    ScenarioOutcome,
    ScenarioSpec,
    UncertainParameter,
    get,
    ids,
    make,
    register,
    run,
)

register(CH2_MIMO)
register(CH3_STABILIZE)
register(CH3_TRACK)
register(CH3_ESTIMATE)
register(L1_STATE_FEEDBACK)
register(L1_DELAY_MARGIN)
register(FLOCKING_IDEAL)
register(FLOCKING_OBSTACLES)
register(CONSENSUS_IDEAL)
register(LEADER_IDEAL)
register(FORMATION_IDEAL)
register(CH4_TWO_AGENT)
register(CH6_FIXED)
register(CH6_SWITCHING)
register(CH7_CONSENSUS)
register(CH7_LEADER)
register(CH8_FORMATION)
register(CH7_CONSENSUS_NETWORK)
register(CH6_FLOCKING_NETWORK)

__all__ = [
    "Param",
    "ScenarioOutcome",
    "ScenarioSpec",
    "UncertainParameter",
    "get",
    "ids",
    "make",
    "register",
    "run",
    "write_outputs",
]
