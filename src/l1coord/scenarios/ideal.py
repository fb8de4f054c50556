"""Ideal-network scenarios: the cooperative laws on ideal agents alone (dissertation ch. 5-8).

Ideal agents are double integrators ``q_i' = p_i``, ``p_i' = u_i`` under one law
of :mod:`l1coord.cooperative`, integrated by the compiled, disk-cached
``l1coord.cooperative.simulate_ideal`` (RK4 by default).  They
are the uncertainty-free reference networks of the chapter-5 framework, and
runnable on their own (one module per idea: :mod:`~l1coord.scenarios.ideal_flocking`,
:mod:`~l1coord.scenarios.ideal_consensus`, :mod:`~l1coord.scenarios.ideal_formation`, with
the machinery they share in :mod:`~l1coord.scenarios.ideal_network` and
:mod:`~l1coord.scenarios.network`):

==================== ==============================================================
id                   law
==================== ==============================================================
flocking-ideal       Olfati-Saber Algorithm 2 (flocking with a virtual leader), 50 agents
flocking-obstacles   Algorithm 3 (balls and corridor walls as beta-agents)
consensus-ideal      second-order consensus on a connected random graph
leader-ideal         consensus with a virtual leader known to some agents
formation-ideal      formation control with collision avoidance, polygon shape
==================== ==============================================================

Every run writes ``result.nc`` (positions ``q`` and velocities ``p`` with dims
``(time, agent, axis)``; ``q_leader``, ``p_leader`` with dims ``(time, axis)``
where there is a leader; the graph as ``adjacency (agent, neighbor)`` for fixed
graphs or the ``radius`` attribute for proximity graphs; obstacles and shape as
variables; the coordination metrics over time as ``metric_<name>``; parameters as
attributes), ``metrics.json`` (initial and final metrics only), ``figures/trajectories.png``,
``figures/metrics.png`` and ``figures/animation.gif``.

Initial conditions are random but reproducible: they are drawn from
``numpy.random.SeedSequence(seed, spawn_key=(1,))``, with ``seed = DEFAULT_SEED``
(2013) when the run's seed is ``None``; an integer seed also draws the declared
uncertain parameters (the initial spread) from ``SeedSequence(seed)``.
"""

from __future__ import annotations

from .ideal_consensus import CONSENSUS_IDEAL, LEADER_IDEAL
from .ideal_flocking import FLOCKING_IDEAL, FLOCKING_OBSTACLES
from .ideal_formation import FORMATION_IDEAL
from .ideal_network import obstacle_clearance
from .network import DEFAULT_SEED, initial_rng

__all__ = [
    "FLOCKING_IDEAL",
    "FLOCKING_OBSTACLES",
    "CONSENSUS_IDEAL",
    "LEADER_IDEAL",
    "FORMATION_IDEAL",
    "DEFAULT_SEED",
    "initial_rng",
    "obstacle_clearance",
]
