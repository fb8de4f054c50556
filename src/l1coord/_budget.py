"""Size a run before allocating it: step counts and the memory of the recorded signals.

Every simulator records its signals into arrays allocated before the loop
starts.  :func:`check_recording` estimates their size and refuses a run whose
records exceed the memory budget, with a message that names the remedy
(``record_every``); :func:`check_steps` refuses a horizon of an absurd number
of steps before any array is sized from it.

The budget, in order of precedence:

1. the ``max_memory`` keyword of the simulator (bytes, or a size such as ``"8G"``);
2. the environment variable ``L1COORD_MAX_MEMORY`` (set by ``l1coord --max-memory``);
3. :data:`DEFAULT_SHARE` (half) of the memory available when the run starts
   (``MemAvailable`` of ``/proc/meminfo``, or the free physical pages).
"""

from __future__ import annotations

import math
import os
import re

from .errors import ParameterTypeError, ValidationError, describe

__all__ = [
    "DEFAULT_SHARE",
    "MAX_STEPS",
    "ENV_VAR",
    "MemoryBudgetError",
    "available_memory",
    "parse_size",
    "format_size",
    "memory_budget",
    "check_steps",
    "check_recording",
]

#: Share of the available memory a run may record into by default.
DEFAULT_SHARE = 0.5
#: Largest number of integration steps of one run (about a day of compute at 1e7 steps/s).
MAX_STEPS = 10**12
#: Environment variable holding the budget in bytes (or a size such as ``"8G"``).
ENV_VAR = "L1COORD_MAX_MEMORY"

_UNITS = {
    "": 1,
    "b": 1,
    "k": 2**10,
    "kb": 10**3,
    "kib": 2**10,
    "m": 2**20,
    "mb": 10**6,
    "mib": 2**20,
    "g": 2**30,
    "gb": 10**9,
    "gib": 2**30,
    "t": 2**40,
    "tb": 10**12,
    "tib": 2**40,
}


class MemoryBudgetError(ValidationError):
    """A run would record more than the memory budget allows, or has too many steps."""


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now, or ``None`` if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def parse_size(name: str, value: float | str) -> int:
    """Bytes from an integer or a size such as ``"512M"``, ``"8G"``, ``"1.5GiB"``, ``"2e9"``."""
    if isinstance(value, bool):
        raise ParameterTypeError(describe(name, "a size in bytes or a text such as '8G'", value))
    if isinstance(value, (int, float)) or hasattr(value, "__index__"):
        number, unit = float(value), ""
    elif isinstance(value, str):
        m = re.fullmatch(r"\s*([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*", value[:64])
        if m is None or m.group(2).lower() not in _UNITS or len(value) > 64:
            raise ValidationError(describe(name, "a size such as 512M, 8G or 2e9 (bytes)", value))
        number, unit = float(m.group(1)), m.group(2).lower()
    else:
        raise ParameterTypeError(describe(name, "a size in bytes or a text such as '8G'", value))
    nbytes = number * _UNITS[unit]
    if not math.isfinite(nbytes) or nbytes <= 0:
        raise ValidationError(describe(name, "a positive size", value))
    return int(nbytes)


def format_size(nbytes: float) -> str:
    """``1536 -> '1.5 KiB'``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(nbytes) < 1024 or unit == "PiB":
            return f"{nbytes:.0f} {unit}" if unit == "B" else f"{nbytes:.3g} {unit}"
        nbytes /= 1024
    return f"{nbytes:.3g} EiB"  # pragma: no cover


def memory_budget(max_memory: int | str | None = None) -> tuple[int | None, str]:
    """The budget in bytes (``None``: unknown, no limit) and where it comes from."""
    if max_memory is not None:
        return parse_size("max_memory", max_memory), "max_memory"
    env = os.environ.get(ENV_VAR)
    if env:
        return parse_size(ENV_VAR, env), "--max-memory"
    avail = available_memory()
    if avail is None:
        return None, ""
    return int(DEFAULT_SHARE * avail), f"{DEFAULT_SHARE:.0%} of the available memory"


def check_steps(name: str, period: float, h: float) -> None:
    """Refuse ``period / h`` steps when it is not finite or above :data:`MAX_STEPS`.

    Called before the step count is computed, so that absurd horizons or steps
    (``t_final=1e300``, ``T_s=1e-300``) give one clear error instead of an
    overflow inside NumPy.
    """
    try:
        ratio = float(period) / float(h)
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        return  # the caller's own validation names the bad value
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        raise MemoryBudgetError(
            describe(
                name,
                f"at most {MAX_STEPS:.0e} integration steps of h = {float(h):g} s",
                period,
                hint=f"{name}/h = {ratio:.3g} steps; shorten {name} or lengthen the step",
            )
        )


def check_recording(
    n_records: int,
    floats_per_record: int,
    *,
    runs: int = 1,
    max_memory: int | str | None = None,
    what: str = "the run",
) -> int:
    """Refuse a recording of ``runs * n_records * floats_per_record`` doubles above the budget.

    Parameters
    ----------
    n_records : int
        Recorded time samples per run (``n_steps // record_every + 1``).
    floats_per_record : int
        Doubles stored per sample of one run (time and every recorded signal).
    runs : int
        Runs recorded together (a batch).
    max_memory : int or str, optional
        Budget (see the module docstring).
    what : str
        What is recorded, for the message.

    Returns
    -------
    int
        The estimated bytes.

    Raises
    ------
    MemoryBudgetError
        The estimate exceeds the budget; the message suggests a ``record_every``
        that fits.
    """
    nbytes = 8 * int(n_records) * int(floats_per_record) * int(runs)
    budget, source = memory_budget(max_memory)
    if budget is not None and nbytes > budget:
        factor = math.ceil(nbytes / budget)
        raise MemoryBudgetError(
            f"{what} would record {n_records} samples of {floats_per_record} values"
            + (f" for {runs} runs" if runs > 1 else "")
            + f", {format_size(nbytes)}, above the memory budget of {format_size(budget)} "
            f"({source}); record fewer samples (record_every at least {factor} times larger), "
            "shorten t_final, or raise the budget (max_memory=, l1coord --max-memory)"
        )
    return nbytes
