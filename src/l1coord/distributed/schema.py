"""The wire format of the distributed framework: key expressions and messages.

Every agent publishes its ideal state under ``l1coord/<run-id>/ideal/<agent>``
(``<agent>`` the decimal index of the agent in the scenario, ``0 .. N-1``) at each
of its broadcast steps, as one message of this schema (version 1, little-endian,
no padding):

=======  ======  =========  ==================================================
offset   bytes   type       field
=======  ======  =========  ==================================================
0        1       uint8      ``version`` (1)
1        1       uint8      ``kind``: 0 ideal state, 1 stop (the sender's run
                            ended at ``step``; no state follows)
2        2       uint16     ``dim``: the number of position components
4        4       uint32     ``agent``: the sender's agent index
8        8       uint64     ``seq``: the agent's message counter, from 0
16       8       int64      ``step``: the broadcast step ``k`` (``t = k h``)
24       8       int64      ``wall_ns``: the sender's wall clock at sending,
                            nanoseconds since the Unix epoch
32       8       float64    ``t``: the simulated time ``k h`` [s]
40       8 dim   float64    ``q``: the ideal position
40+8dim  8 dim   float64    ``p``: the ideal velocity
=======  ======  =========  ==================================================

A planar agent's state message is 72 bytes.  A reader refuses a message whose
version it does not know or whose length does not match its ``dim``.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from ..errors import ValidationError, describe

__all__ = [
    "VERSION",
    "IDEAL",
    "STOP",
    "HEADER",
    "Message",
    "pack",
    "unpack",
    "ideal_key",
    "ideal_keys",
    "stop_key",
    "alive_key",
    "check_run_id",
]

#: The schema's version, the message's first byte.
VERSION = 1
#: Message kind: an ideal state.
IDEAL = 0
#: Message kind: the sender's run ended at the message's step (no state follows).
STOP = 1
#: The fixed header: version, kind, dim, agent, seq, step, wall_ns, t.
HEADER = struct.Struct("<BBHIQqqd")


class Message(NamedTuple):
    """One decoded message; ``q`` and ``p`` are empty for a stop message."""

    kind: int
    agent: int
    seq: int
    step: int
    wall_ns: int
    t: float
    q: np.ndarray
    p: np.ndarray


def pack(agent: int, seq: int, step: int, t: float, q, p, wall_ns: int, kind: int = IDEAL) -> bytes:
    """The bytes of one message (``q``, ``p`` of length ``dim``; ignored for a stop)."""
    if kind == STOP:
        return HEADER.pack(VERSION, STOP, 0, agent, seq, step, wall_ns, t)
    q = np.asarray(q, dtype="<f8").ravel()
    p = np.asarray(p, dtype="<f8").ravel()
    head = HEADER.pack(VERSION, IDEAL, q.size, agent, seq, step, wall_ns, t)
    return head + q.tobytes() + p.tobytes()


def unpack(data: bytes) -> Message:
    """Decode one message; refuses an unknown version or a malformed length."""
    if len(data) < HEADER.size:
        raise ValidationError(
            describe("message", f"at least {HEADER.size} bytes", f"{len(data)} bytes")
        )
    version, kind, dim, agent, seq, step, wall_ns, t = HEADER.unpack_from(data)
    if version != VERSION:
        raise ValidationError(describe("message version", str(VERSION), version))
    if kind == STOP:
        empty = np.zeros(0)
        return Message(STOP, agent, seq, step, wall_ns, t, empty, empty)
    if kind != IDEAL or len(data) != HEADER.size + 16 * dim:
        raise ValidationError(
            describe(
                "message",
                f"kind 0 or 1 and {HEADER.size} + 16 dim bytes",
                f"kind {kind}, dim {dim}, {len(data)} bytes",
            )
        )
    x = np.frombuffer(data, dtype="<f8", offset=HEADER.size, count=2 * dim).astype(float)
    return Message(IDEAL, agent, seq, step, wall_ns, t, x[:dim], x[dim:])


def check_run_id(run_id: str) -> str:
    """Refuse a run id that is not one key-expression chunk of letters, digits, ``-``,
    ``_`` and ``.``."""
    ok = isinstance(run_id, str) and run_id and all(c.isalnum() or c in "-_." for c in run_id)
    if not ok:
        raise ValidationError(
            describe("run_id", "letters, digits, '-', '_' or '.' (one key chunk)", run_id)
        )
    return run_id


def ideal_key(run_id: str, agent: int) -> str:
    """``l1coord/<run-id>/ideal/<agent>``."""
    return f"l1coord/{run_id}/ideal/{int(agent)}"


def ideal_keys(run_id: str) -> str:
    """The key expression of every agent's ideal state in a run."""
    return f"l1coord/{run_id}/ideal/*"


def stop_key(run_id: str) -> str:
    """``l1coord/<run-id>/stop``: a process's run ended (a stop message, real-time clock)."""
    return f"l1coord/{run_id}/stop"


def alive_key(run_id: str, process: str) -> str:
    """The liveliness token of one process of a run: ``l1coord/<run-id>/alive/<process>``."""
    return f"l1coord/{run_id}/alive/{process}"
