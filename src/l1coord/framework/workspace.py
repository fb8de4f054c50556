"""The typed groups of arrays the compiled framework loop works on.

Each group is a ``NamedTuple``, which Numba compiles as a named tuple of
arrays and numbers, so the chunk of the loop
(:mod:`l1coord.framework.template`) takes nine arguments instead of a long
positional list, and the names say what each array is.  The arrays are
shared with Python: the loop writes into them in place.

The input delay between the trackers and their agents is a kernel bound as
``input_delay``: :func:`no_input_delay` (the trackers' output itself) or
:func:`ring_input_delay` (the delay line of :mod:`l1coord.sim.templates`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "Steps",
    "IdealState",
    "AgentState",
    "Recorder",
    "DelayLine",
    "no_input_delay",
    "ring_input_delay",
]


class Steps(NamedTuple):
    """The loop's timing: horizon ``n_total`` steps of ``h``, a tracker sample every
    ``n_sample`` steps, a record every ``rec_every``, the ideal network stepping every
    ``m_ideal`` steps with ``ideal_method`` (0 Euler, 1 RK4), the divergence ``bound``, and
    the index of the run's tracker among those the loop was compiled for (``tracker``)."""

    n_total: int
    h: float
    n_sample: int
    rec_every: int
    bound: float
    ideal_method: int
    m_ideal: int
    tracker: int = 0


class IdealState(NamedTuple):
    """The ideal network: positions ``Q`` and velocities ``P`` (N, dim), its controls
    ``UC``, the leader ``lead`` (3 dim,), RK4 scratch ``S`` (6, N, dim), and the multirate
    step's ends ``MR`` (6, N, dim)."""

    Q: np.ndarray
    P: np.ndarray
    UC: np.ndarray
    lead: np.ndarray
    S: np.ndarray
    MR: np.ndarray


class AgentState(NamedTuple):
    """The real agents and their trackers, one row per agent: states ``X``, model
    parameters ``PP`` and ``kind``; tracker parameters ``PC`` and states ``CS``; gains
    ``KQ``; measurements ``Y``, controls ``U``, references ``REF``; the stepper's scratch
    ``W`` (5, nx), or (N, 5, nx) for the parallel loop (one per agent); the delayed
    controls ``UD``; ``DIV`` (N,) int64, the parallel loop's divergence flags; and
    ``HOST``: 1 for an agent this loop steps, else 0 (an agent stepped by another
    process, :mod:`l1coord.distributed`)."""

    X: np.ndarray
    PP: np.ndarray
    kind: np.ndarray
    CS: np.ndarray
    PC: np.ndarray
    KQ: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    REF: np.ndarray
    W: np.ndarray
    UD: np.ndarray
    DIV: np.ndarray
    HOST: np.ndarray


class Recorder(NamedTuple):
    """Recorded rows: times ``T``, ideal ``Q``, ``P``, real ``X``, controls ``U``,
    references ``REF``, tracker states ``CS``, leader ``L``."""

    T: np.ndarray
    Q: np.ndarray
    P: np.ndarray
    X: np.ndarray
    U: np.ndarray
    REF: np.ndarray
    CS: np.ndarray
    L: np.ndarray


class DelayLine(NamedTuple):
    """Ring buffer ``UB`` (n_buf, N, dim) of the trackers' outputs for a delay
    ``tau = (nd + fr) h``."""

    UB: np.ndarray
    nd: int
    fr: float


def no_input_delay(k, U, line, UD):
    """The agents receive the trackers' output ``U`` itself."""
    return U


def ring_input_delay(k, U, line, UD):
    """Store ``U`` of step ``k``; write into ``UD`` and return what the agents receive:
    ``(1 - fr) U[k - nd] + fr U[k - nd - 1]``, zero before ``t = 0`` (``fr = 0`` copies,
    so ``tau = 0`` is the undelayed loop bit for bit)."""
    UB = line.UB
    nd = line.nd
    fr = line.fr
    n, d = U.shape
    nb = UB.shape[0]
    slot = k % nb
    kd = k - nd
    for i in range(n):
        for a in range(d):
            UB[slot, i, a] = U[i, a]
            if kd < 0:
                UD[i, a] = 0.0
            elif fr == 0.0:
                UD[i, a] = UB[kd % nb, i, a]
            elif kd == 0:
                UD[i, a] = (1.0 - fr) * UB[0, i, a]
            else:
                UD[i, a] = (1.0 - fr) * UB[kd % nb, i, a] + fr * UB[(kd - 1) % nb, i, a]
    return UD
