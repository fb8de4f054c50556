"""Cooperative laws on ideal agents (dissertation ch. 5-8).

Ideal agents are double integrators ``q_i' = p_i``, ``p_i' = u_i`` in ``R^dim``
(``dim`` 2 or 3).  Each law is a frozen dataclass, validated at construction,
with

* ``pack() -> float64 array``: its parameters for the kernel;
* ``kernel``: a plain function (``math`` and supported NumPy only, registered
  with ``numba.extending.register_jitable``, so it runs as plain Python and
  compiles inside ``numba.njit`` code);
* ``validate(q0, p0, topology)``: checks the initial states and the graph
  assumptions the law needs (connectivity, informed agents, obstacles);
* ``proximity_radius``: the Euclidean range of the proximity graph the law runs
  on, or ``None`` for laws on a fixed graph or schedule;
* ``loop_kernels()``: the kernel the compiled loops bind as ``law_accel``
  (:mod:`l1coord.cooperative.base`; a law of your own is a
  :class:`UserLaw`).

Every law is a :class:`CooperativeLaw`; :func:`simulate_ideal` runs one on an
ideal network alone.

Kernel signature (uniform across laws)
--------------------------------------
::

    status = kernel(t, q, p, prm, indptr, indices, weights, leader, out)

=========  ======================  =============================================
argument   type / shape            meaning
=========  ======================  =============================================
t          float                   time
q, p       float64 (N, dim)        positions and velocities of the ideal agents
prm        float64 (P,)            ``law.pack()``
indptr     int64 (N + 1,)          CSR graph: row ``i`` = the agents ``i``
indices    int64 (nnz,)            listens to (``a_ij > 0``), from
weights    float64 (nnz,)          ``FixedTopology.csr()`` or the neighbour search
leader     float64 (3 dim,)        virtual leader ``[q_r, p_r, a_r]`` (ignored by
                                   laws without one)
out        float64 (N, dim), out   the control ``u`` (accelerations)
status     int                     ``-1``, or the first agent found in collision
=========  ======================  =============================================

Nothing is allocated; ``out`` is overwritten.
"""

from .base import CooperativeLaw, UserLaw
from .consensus import Consensus, LeaderConsensus, consensus_accel, leader_consensus_accel
from .flocking import (
    FixedGraphFlocking,
    FlockingAlgorithm1,
    FlockingAlgorithm2,
    FlockingAlgorithm3,
    flocking_alpha_accel,
    flocking_beta_accel,
    flocking_fixed_accel,
    flocking_gamma_accel,
)
from .formation import Formation, formation_accel
from .ideal import IdealRun, simulate_ideal
from .neighbors import (
    CELL_LIST_CROSSOVER,
    proximity_auto,
    proximity_cell_list,
    proximity_dense,
    proximity_neighbors,
)

__all__ = [
    "CooperativeLaw",
    "UserLaw",
    "simulate_ideal",
    "IdealRun",
    "FlockingAlgorithm1",
    "FlockingAlgorithm2",
    "FlockingAlgorithm3",
    "FixedGraphFlocking",
    "Consensus",
    "LeaderConsensus",
    "Formation",
    "flocking_alpha_accel",
    "flocking_gamma_accel",
    "flocking_beta_accel",
    "flocking_fixed_accel",
    "consensus_accel",
    "leader_consensus_accel",
    "formation_accel",
    "CELL_LIST_CROSSOVER",
    "proximity_neighbors",
    "proximity_auto",
    "proximity_cell_list",
    "proximity_dense",
]
