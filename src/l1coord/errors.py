"""Exception classes of l1coord.

Every error raised on bad user input derives from :class:`L1CoordError` and
from the matching built-in (``ValueError``, ``TypeError`` or ``KeyError``), so
callers can catch either.  Messages name the argument, what was expected and
what was given; :func:`describe` formats that consistently.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "L1CoordError",
    "ValidationError",
    "ShapeError",
    "ParameterTypeError",
    "UnknownNameError",
    "ConfigError",
    "CompilationError",
    "SimulationError",
    "KernelError",
    "OutputError",
    "OptionalDependencyError",
    "describe",
    "did_you_mean",
]


class L1CoordError(Exception):
    """Base class of every exception raised by l1coord."""


class ValidationError(L1CoordError, ValueError):
    """A value is of the right type but violates a requirement (shape, sign, stability...)."""


class ShapeError(ValidationError):
    """An array has the wrong shape or number of dimensions."""


class ParameterTypeError(L1CoordError, TypeError):
    """An argument has the wrong type."""


class UnknownNameError(L1CoordError, KeyError):
    """An unknown scenario id, option or parameter name."""

    def __str__(self) -> str:  # KeyError would print the repr of its argument
        return str(self.args[0]) if self.args else ""


class ConfigError(ValidationError):
    """A configuration file is unreadable or holds a bad key or value."""


class CompilationError(L1CoordError, TypeError):
    """A user-supplied function could not be compiled by Numba."""


class SimulationError(L1CoordError, RuntimeError):
    """A simulation diverged or otherwise failed; carries time, state index and agent."""

    def __init__(
        self,
        message: str,
        *,
        time: float | None = None,
        index: int | None = None,
        agent: int | None = None,
    ):
        super().__init__(message)
        self.time = time
        self.index = index
        self.agent = agent


class KernelError(SimulationError):
    """A user's kernel raised an exception, or returned or wrote a result of the wrong size.

    The message names the kernel (its role and function name); ``time`` is the
    simulation time when it is known.
    """


class OutputError(L1CoordError, OSError):
    """An output directory or file cannot be written."""


class OptionalDependencyError(L1CoordError, ImportError):
    """A feature needs an optional package that is not installed; the message names the extra."""


def _short(value: object, limit: int = 120) -> str:
    if isinstance(value, str) and len(value) > 4 * limit:
        value = value[: 4 * limit]
    text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe(name: str, expected: str, given: object, *, hint: str | None = None) -> str:
    """Format ``argument 'name': expected ..., got ...`` with an optional fix."""
    msg = f"argument {name!r}: expected {expected}, got {_short(given)}"
    if hint:
        msg += f" ({hint})"
    return msg


_MAX_SUGGEST = 200


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest choice, or ``""``.

    A ``word`` more than three times as long as every choice cannot reach the
    similarity cutoff (0.5) with any of them, and one above 200 characters is
    not a typo: either gets no suggestion, in constant time however long it is.
    """
    choices = [str(c) for c in choices]
    if (
        not isinstance(word, str)
        or not choices
        or len(word) > min(_MAX_SUGGEST, 3 * max(len(c) for c in choices))
    ):
        return ""
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.5)
    if not close:  # case-insensitive second try ("TS" -> "T_s")
        lower = {c.lower(): c for c in choices}
        close = [
            lower[c] for c in difflib.get_close_matches(word.lower(), list(lower), n=1, cutoff=0.5)
        ]
    return f"; did you mean {close[0]!r}?" if close else ""
