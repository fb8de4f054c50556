"""Helpers shared by every network scenario: the ideal-network ones and those on the framework.

Seeds of the initial conditions, initial layouts (jittered grid, regular polygon), the
virtual leader's initial state, the group size check, the fixed graphs chosen by
parameter, and the ``(description, measured, passed)`` tuple of a check.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..cooperative import Formation
from ..errors import ValidationError, describe
from ..graphs import FixedTopology, complete, cycle, path, random_connected
from .spec import Param

__all__ = [
    "DEFAULT_SEED",
    "initial_rng",
    "grid_positions",
    "polygon_shape",
    "leader_state",
    "n_agents",
    "fixed_graph",
    "graph_params",
    "check",
    "formation_law",
    "animation_params",
]

DEFAULT_SEED = 2013
"""Seed of the initial conditions of a run with ``seed=None``."""


def initial_rng(seed: int | None) -> np.random.Generator:
    """Generator of the initial conditions: ``SeedSequence(seed or DEFAULT_SEED, spawn_key=(1,))``.

    Independent of the stream ``SeedSequence(seed)`` that draws the uncertain
    parameters (:meth:`~l1coord.scenarios.spec.ScenarioSpec.sampled_values`).
    """
    root = DEFAULT_SEED if seed is None else int(seed)
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=(1,)))


def grid_positions(
    n: int, spacing: float, jitter: float, rng: np.random.Generator, *, aspect: float = 1.0
) -> np.ndarray:
    """``n`` points of a grid of ``spacing``, centred, plus ``uniform(-jitter, jitter)``.

    The grid has ``ceil(sqrt(aspect n))`` columns (``aspect = 1``: square; ``2``: about
    twice as wide as high) and is filled row by row.
    """
    cols = int(math.ceil(math.sqrt(aspect * n)))
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(int(math.ceil(n / cols)))), -1)
    g = g.reshape(-1, 2)[:n].astype(float) * spacing
    g -= g.mean(axis=0)
    return g + rng.uniform(-jitter, jitter, g.shape)


def polygon_shape(n: int, radius: float) -> np.ndarray:
    """Desired positions ``c_i = radius (cos(2 pi i/n), sin(2 pi i/n))``."""
    ang = 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(ang), np.sin(ang)])


def leader_state(values: Mapping[str, Any]) -> np.ndarray:
    """Virtual leader ``[q_0, p_0, a_0]`` at ``t = 0``, shape ``(3, 2)``.

    From the parameters ``leader_x``, ``leader_y``, ``leader_vx``, ``leader_vy`` and,
    where the scenario declares them, ``leader_ax``, ``leader_ay`` (else no acceleration).
    """
    return np.array(
        [
            [values["leader_x"], values["leader_y"]],
            [values["leader_vx"], values["leader_vy"]],
            [values.get("leader_ax", 0.0), values.get("leader_ay", 0.0)],
        ]
    )


def n_agents(values: Mapping[str, Any], minimum: int) -> int:
    """The parameter ``n_agents``, checked to be at least ``minimum``.

    Raises
    ------
    ValidationError
        Fewer agents than ``minimum``.
    """
    n = values["n_agents"]
    if n < minimum:
        raise ValidationError(describe("n_agents", f"at least {minimum} agents", n))
    return int(n)


def fixed_graph(values: Mapping[str, Any], n: int) -> FixedTopology:
    """The undirected graph named by the parameter ``graph`` on ``n`` agents.

    ``"random"``: :func:`~l1coord.graphs.random_connected` with the parameters
    ``edge_probability`` and ``graph_seed``; ``"cycle"``, ``"path"``, ``"complete"``.
    """
    kind = values["graph"]
    if kind == "random":
        return random_connected(
            n, values["edge_probability"], np.random.SeedSequence(values["graph_seed"])
        )
    return {"cycle": cycle, "path": path, "complete": complete}[kind](n)


def graph_params(choices: tuple[str, ...], edge_probability: float) -> dict[str, Param]:
    """The parameters of :func:`fixed_graph`: ``graph`` (one of ``choices``), ``edge_probability``
    and ``graph_seed`` of the random graph."""
    return {
        "graph": Param(
            "random",
            "str",
            "communication graph (undirected)",
            choices=choices,
            our_choice=True,
        ),
        "edge_probability": Param(
            edge_probability,
            "float",
            "random graph: extra-edge probability (a random spanning tree keeps it connected)",
            our_choice=True,
        ),
        "graph_seed": Param(7, "int", "random graph: seed of its SeedSequence", our_choice=True),
    }


def check(desc: str, value: Any, passed: bool, fmt: str = ".4g") -> tuple[str, str, bool]:
    """One ``(description, measured, passed)`` tuple; a finite float is formatted with ``fmt``."""
    return (
        desc,
        format(value, fmt) if isinstance(value, float) and math.isfinite(value) else str(value),
        bool(passed),
    )


def formation_law(shape: np.ndarray, values: Mapping[str, Any]) -> Formation:
    """The formation law on ``shape`` with the gains and radii of the parameters.

    ``k_f``, ``k_v``, ``detection_radius``, ``safety_radius``, ``k_c`` and ``k_d``
    (:class:`~l1coord.cooperative.Formation`).
    """
    return Formation(
        shape,
        k_f=values["k_f"],
        k_v=values["k_v"],
        detection_radius=values["detection_radius"],
        safety_radius=values["safety_radius"],
        k_c=values["k_c"],
        k_d=values["k_d"],
    )


def animation_params(frames: int, fps: float) -> dict[str, Param]:
    """The parameters ``animation_frames`` and ``animation_fps`` of ``figures/animation.gif``."""
    return {
        "animation_frames": Param(
            frames,
            "int",
            "frames of figures/animation.gif (evenly spaced recorded times)",
            our_choice=True,
        ),
        "animation_fps": Param(
            fps, "float", "frames per second of figures/animation.gif", our_choice=True
        ),
    }
