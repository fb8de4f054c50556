"""The Zenoh session of a distributed run: a safe configuration by default.

Every process of a run opens one Zenoh session in **peer** mode with multicast and
gossip scouting switched off: it listens on its own explicit endpoint and connects
to the endpoints of the other processes of the run (a full mesh; peers do not
forward each other's messages) and to any endpoint given with ``--connect`` (a
Zenoh router, say).  Nothing is discovered and nothing is announced, so by default
no packet leaves the loopback interface.  ``eclipse-zenoh`` is imported on first
use (the ``distributed`` extra).
"""

from __future__ import annotations

import json
import socket

from .._optional import require
from ..errors import ValidationError, describe

__all__ = ["zenoh", "session_config", "free_endpoints", "check_endpoint", "open_session"]


def zenoh():
    """The ``zenoh`` module (the optional ``eclipse-zenoh`` package)."""
    return require("zenoh", "l1coord.distributed")


def _host_port(endpoint: str) -> tuple[str, int]:
    proto, sep, rest = str(endpoint).partition("/")
    host, colon, port = rest.rpartition(":")
    if proto != "tcp" or not sep or not colon or not host or not port.isdigit():
        raise ValidationError(
            describe("endpoint", "a Zenoh TCP endpoint 'tcp/HOST:PORT'", endpoint)
        )
    return host.strip("[]"), int(port)


def check_endpoint(endpoint: str, *, listen: bool) -> str:
    """Refuse a malformed endpoint and, for ``listen``, one that cannot be bound (tried
    with a plain socket, released at once)."""
    host, port = _host_port(endpoint)
    if listen:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            with socket.socket(family, socket.SOCK_STREAM) as s:
                s.bind((host, port))
        except OSError as exc:
            raise ValidationError(
                describe(
                    "--listen",
                    "an endpoint this machine can bind",
                    f"{endpoint} ({exc.strerror or exc})",
                )
            ) from None
    return endpoint


def free_endpoints(count: int, host: str = "127.0.0.1") -> list[str]:
    """``count`` distinct ``tcp/127.0.0.1:PORT`` endpoints on ports the OS chose free."""
    socks = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind((host, 0))
            socks.append(s)
        return [f"tcp/{host}:{s.getsockname()[1]}" for s in socks]
    finally:
        for s in socks:
            s.close()


def session_config(listen: list[str], connect: list[str]):
    """The Zenoh configuration of one process: peer mode, no scouting, explicit
    ``listen`` and ``connect`` endpoints, quick reconnection."""
    z = zenoh()
    cfg = z.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    cfg.insert_json5(
        "connect/retry",
        json.dumps({"period_init_ms": 20, "period_max_ms": 250, "period_increase_factor": 2}),
    )
    return cfg


def open_session(listen: list[str], connect: list[str]):
    """Open the process's Zenoh session (:func:`session_config`)."""
    return zenoh().open(session_config(listen, connect))
