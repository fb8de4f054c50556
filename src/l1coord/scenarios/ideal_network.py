"""Shared machinery of the ideal-network scenarios (:mod:`l1coord.scenarios.ideal`).

Every ideal-network scenario runs one cooperative law of :mod:`l1coord.cooperative` on ideal
agents with the compiled ideal-network integrator and assembles the same outcome: the
dataset, the initial and final coordination metrics, the figures.  The helpers shared with
the framework scenarios (seeds, layouts, graphs) are in :mod:`l1coord.scenarios.network`.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from ..cooperative.ideal import IdealRun, simulate_ideal
from ..graphs import FixedTopology, Topology
from ..plotting.network import Obstacles, animate_network, plot_metrics, plot_trajectories
from . import network
from .network import DEFAULT_SEED, animation_params, graph_params
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = [
    "GRAPH_PARAMS",
    "OUTPUTS",
    "obstacle_clearance",
    "run_params",
    "simulate_network",
    "run_status",
    "build_outcome",
    "plot_outcome",
    "failed_checks",
    "check",
    "final_values",
]

_AXES = ("x", "y")


def obstacle_clearance(q: ArrayLike, obstacles: Obstacles) -> float | np.ndarray:
    """Smallest distance from any agent to an obstacle surface:
    ``min(||q_i - y_k|| - R_k, (q_i - y_w).a_w)``.

    ``q`` of shape ``(N, dim)`` (returns a float) or ``(T, N, dim)`` (a ``(T,)``
    array); ``+inf`` without obstacles.  Negative inside an obstacle.
    """
    q = np.asarray(q, dtype=float)
    single = q.ndim == 2
    q3 = q[None] if single else q
    out = np.full(q3.shape[0], np.inf)
    for c, r in zip(obstacles.sphere_centres, obstacles.sphere_radii):
        out = np.minimum(out, (np.linalg.norm(q3 - c, axis=2) - r).min(axis=1))
    for y, a in zip(obstacles.wall_points, obstacles.wall_normals):
        out = np.minimum(out, ((q3 - y) @ a).min(axis=1))
    return float(out[0]) if single else out


def run_params(
    t_final: float, h: float, record_every: int, frames: int = 120, fps: float = 12.0
) -> dict[str, Param]:
    """Parameters every ideal-network scenario has: horizon, stepping, records, animation."""
    return {
        "t_final": Param(t_final, "float", "horizon [s]"),
        "h": Param(h, "float", "integration step [s]", our_choice=True),
        "method": Param("rk4", "str", "integrator of the ideal network", choices=("rk4", "euler")),
        "record_every": Param(record_every, "int", "keep every n-th step", our_choice=True),
        **animation_params(frames, fps),
    }


#: Parameters of :func:`~l1coord.scenarios.network.fixed_graph`.
GRAPH_PARAMS = graph_params(("random", "cycle", "path", "complete"), 0.2)


def simulate_network(
    law: object,
    q0: np.ndarray,
    p0: np.ndarray,
    topology: Topology,
    values: Mapping[str, Any],
    leader: np.ndarray | None,
) -> tuple[IdealRun, dict[str, float]]:
    """Run the ideal network over ``t_final``; the compile (or cache load) timed apart.

    Returns the run and ``{"compile_s", "simulate_s"}``.
    """
    kw = dict(topology=topology, leader=leader, method=values["method"], h=values["h"])
    t0 = time.perf_counter()
    # compile or load from the cache; a collision is the scenario's status, not an error
    simulate_ideal(law, q0, p0, t_final=values["h"], throw=False, **kw)
    t1 = time.perf_counter()
    run = simulate_ideal(
        law,
        q0,
        p0,
        t_final=values["t_final"],
        record_every=values["record_every"],
        throw=False,
        **kw,
    )
    t2 = time.perf_counter()
    return run, {"compile_s": t1 - t0, "simulate_s": t2 - t1}


def run_status(run: IdealRun) -> tuple[str, str]:
    """Scenario status and message of an ideal run (``success``, ``collision``, ``diverged``)."""
    if run.status == "success":
        return "success", ""
    kind = "collision" if run.status == "collision" else "diverged"
    what = (
        "came within the safety distance of a neighbour or an obstacle"
        if kind == "collision"
        else "reached a non-finite state"
    )
    return kind, f"agent {run.agent} {what} at t = {run.t_end:.6g} s"


def build_outcome(
    spec: ScenarioSpec,
    seed: int | None,
    values: Mapping[str, Any],
    run: IdealRun,
    timing: dict[str, float],
    *,
    series: dict[str, np.ndarray],
    finals: dict[str, float],
    graph: FixedTopology | None = None,
    radius: float | None = None,
    obstacles: Obstacles | None = None,
    shape: np.ndarray | None = None,
    with_leader: bool,
    attrs: dict[str, Any],
    extra: dict[str, Any],
) -> ScenarioOutcome:
    """The outcome of an ideal-network run: dataset, metrics, status and figure inputs.

    The dataset holds ``q``, ``p`` (dims ``(time, agent, axis)``), the leader, the graph
    (``adjacency``) or obstacles or shape where given, and ``metric_<name>`` for each of
    ``series``; ``metrics`` the initial values of ``series``, ``finals``, the sampled
    parameters and the time reached.
    """
    n, dim = run.q.shape[1:]
    coords = {
        "time": ("time", run.time, {"units": "s"}),
        "agent": np.arange(n),
        "axis": list(_AXES[:dim]),
    }
    data = {
        "q": (("time", "agent", "axis"), run.q, {"long_name": "ideal agent positions"}),
        "p": (("time", "agent", "axis"), run.p, {"long_name": "ideal agent velocities"}),
    }
    if with_leader:
        data["q_leader"] = (
            ("time", "axis"),
            run.leader[:, :dim],
            {"long_name": "virtual leader position"},
        )
        data["p_leader"] = (
            ("time", "axis"),
            run.leader[:, dim : 2 * dim],
            {"long_name": "virtual leader velocity"},
        )
    if graph is not None:
        data["adjacency"] = (
            ("agent", "neighbor"),
            graph.adjacency,
            {"long_name": "a_ij > 0: agent i listens to agent j"},
        )
        coords["neighbor"] = np.arange(n)
    if obstacles is not None:
        data["sphere_centre"] = (("sphere", "axis"), obstacles.sphere_centres.reshape(-1, dim))
        data["sphere_radius"] = (("sphere",), obstacles.sphere_radii)
        data["wall_point"] = (("wall", "axis"), obstacles.wall_points.reshape(-1, dim))
        data["wall_normal"] = (("wall", "axis"), obstacles.wall_normals.reshape(-1, dim))
    if shape is not None:
        data["shape"] = (("agent", "axis"), shape, {"long_name": "desired formation c_i"})
    for name, vals in series.items():
        data[f"metric_{name}"] = (("time",), np.asarray(vals, dtype=float))
    status, message = run_status(run)
    ds = xr.Dataset(data, coords=coords)
    ds.attrs = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "initial_condition_seed": DEFAULT_SEED if seed is None else int(seed),
        "parameters": json.dumps(spec.describe()["parameters"]),
        "status": status,
        "message": message,
        "proximity_radius": -1.0 if radius is None else float(radius),
        **attrs,
    }
    metrics = {
        "initial": {k: float(np.asarray(v)[0]) for k, v in series.items()},
        "final": finals,
        "sampled_parameters": {u.name: values[u.name] for u in spec.uncertain},
        "time_reached_s": run.t_end,
    }
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=timing,
        extra={
            "radius": radius,
            "graph": graph,
            "obstacles": obstacles,
            "leader": with_leader,
            **extra,
        },
    )


def plot_outcome(outcome: ScenarioOutcome, figures_dir: str | os.PathLike) -> list[pathlib.Path]:
    """Trajectories, metrics over time and the animation of an ideal-network outcome."""
    ds = outcome.dataset
    spec = outcome.spec
    figs = pathlib.Path(figures_dir)
    q = ds["q"].values
    lead = ds["q_leader"].values if "q_leader" in ds else None
    graph = outcome.extra.get("graph")
    edges = (
        {"adjacency": graph.adjacency} if graph is not None else {"radius": outcome.extra["radius"]}
    )
    obstacles = outcome.extra.get("obstacles")
    series = {k[len("metric_") :]: ds[k].values for k in ds.data_vars if k.startswith("metric_")}
    out = [
        plot_trajectories(
            figs / "trajectories.png",
            q,
            leader=lead,
            obstacles=obstacles,
            title=spec.title,
            **edges,
        ),
        plot_metrics(
            figs / "metrics.png",
            ds["time"].values,
            series,
            log=outcome.extra.get("log", ()),
            title=spec.title,
        ),
        animate_network(
            figs / "animation.gif",
            ds["time"].values,
            q,
            leader=lead,
            obstacles=obstacles,
            frames=spec["animation_frames"],
            fps=spec["animation_fps"],
            title=spec.id,
            **edges,
        ),
    ]
    return out


#: Files every ideal-network scenario writes.
OUTPUTS = (
    "result.nc",
    "metrics.json",
    "figures/trajectories.png",
    "figures/metrics.png",
    "figures/animation.gif",
)


def failed_checks(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]] | None:
    """The one failing check of a run that did not complete, else ``None``."""
    if outcome.status != "success":
        return [("run completes", f"{outcome.status}: {outcome.message}", False)]
    return None


def check(desc: str, value: Any, passed: bool, fmt: str = ".3g") -> tuple[str, str, bool]:
    """:func:`l1coord.scenarios.network.check`, three significant digits by default."""
    return network.check(desc, value, passed, fmt)


def final_values(series: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Final value of each series; the run's minimum of the distances and clearances."""
    out = {k: float(np.asarray(v)[-1]) for k, v in series.items()}
    if "min_distance" in series:
        out["min_distance_over_run"] = float(np.min(series["min_distance"]))
    if "obstacle_clearance" in series:
        out["obstacle_clearance_over_run"] = float(np.min(series["obstacle_clearance"]))
    return out
