"""Reading TOML configuration files with one-line errors that name the file and key."""

from __future__ import annotations

import os
import pathlib
import tomllib
from typing import Any

from .errors import ConfigError

__all__ = ["read_toml", "table", "shown"]


def shown(value: Any, limit: int = 60) -> str:
    """``repr`` of a key or value, cut to about ``limit`` characters for a message."""
    if isinstance(value, str) and len(value) > limit:
        return repr(value[:limit]) + f"... ({len(value)} characters)"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed TOML file ``path``; unreadable, non-UTF-8 or invalid files are ConfigErrors."""
    name = str(path)
    try:
        raw = pathlib.Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"config file {name!r}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"config file {name!r}: is a directory, not a file") from None
    except OSError as exc:
        raise ConfigError(f"config file {name!r}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError(
            f"config file {name!r}: not UTF-8 text (byte 0x{raw[exc.start]:02x} "
            f"on line {line}); TOML files must be UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {name!r}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"config file {name!r}: not valid TOML (nested too deeply)") from None


def table(path: str | os.PathLike, key: str, value: Any) -> dict[str, Any]:
    """``value`` if it is a TOML table of plain values, else a ConfigError naming file and key."""
    if isinstance(value, dict):
        for k, v in value.items():
            if isinstance(v, dict):
                raise ConfigError(
                    f"config file {str(path)!r}: key {shown(f'{key}.{k}')}: "
                    "expected a value, got a table"
                )
        return value
    raise ConfigError(
        f"config file {str(path)!r}: key {shown(key)}: expected a table "
        f"([{key}] with key = value lines), got {type(value).__name__} "
        f"{shown(value)}"
    )
