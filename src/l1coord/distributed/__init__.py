"""The chapter-5 framework with its agents in separate OS processes, over Eclipse Zenoh.

Each agent needs only its own plant, tracker and ideal agent and the ideal states
of its neighbours (chapter 5), so the agents may run as separate nodes: each
process steps a share of the agents with the framework's compiled loop
(:mod:`l1coord.framework.template`) and, every ``T_c``, publishes its agents' ideal
states under ``l1coord/<run-id>/ideal/<agent>`` (:mod:`l1coord.distributed.schema`)
and writes its neighbours' into the communication model's receive buffers
(:mod:`l1coord.framework.network`).  A lock-step clock gives the in-process
framework's trajectories; a real-time clock paces every process by the wall clock.
See ``docs/distributed.md``.  Needs the optional ``eclipse-zenoh`` package (extra
``distributed``), imported on first use.
"""

from .runner import CLOCKS, DEGRADED, Cluster, shares, simulate_distributed
from .schema import Message, ideal_key, pack, unpack

__all__ = [
    "CLOCKS",
    "DEGRADED",
    "Cluster",
    "Message",
    "ideal_key",
    "pack",
    "shares",
    "simulate_distributed",
    "unpack",
]
