"""Lazy imports of optional dependencies (internal).

networkx, python-control, Optuna and Eclipse Zenoh are not needed at run time; the
functions that use them import them on first use through :func:`require`, which
names the extra that installs the package.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import OptionalDependencyError

__all__ = ["require"]

#: import name -> (distribution name, l1coord extra that installs it)
_EXTRAS = {
    "networkx": ("networkx", "graphs"),
    "control": ("control", "control"),
    "optuna": ("optuna", "tune"),
    "zenoh": ("eclipse-zenoh", "distributed"),
}


def require(module: str, purpose: str) -> ModuleType:
    """Import an optional dependency or raise :class:`OptionalDependencyError`.

    Parameters
    ----------
    module : str
        Import name, a key of ``_EXTRAS``.
    purpose : str
        What needs it, for the message (e.g. ``"FixedTopology.to_networkx"``).
    """
    dist, extra = _EXTRAS[module]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise OptionalDependencyError(
            f"{purpose} needs the optional package {dist!r}, which is not installed: "
            f"pip install 'l1coord[{extra}]' (or pip install {dist})"
        ) from exc
