"""Ideal-network scenarios: the cooperative laws on ideal agents alone (dissertation ch. 5-8).

Ideal agents are double integrators ``q_i' = p_i``, ``p_i' = u_i`` under one law
of :mod:`l1coord.cooperative`, integrated by the compiled, disk-cached
``l1coord.cooperative.simulate_ideal`` (RK4 by default).  They
are the uncertainty-free reference networks of the chapter-5 framework, and
runnable on their own:

==================== ==============================================================
id                   law
==================== ==============================================================
flocking-ideal       Olfati-Saber Algorithm 2 (flocking with a virtual leader), 50 agents
flocking-obstacles   Algorithm 3 (balls and corridor walls as beta-agents)
consensus-ideal      second-order consensus on a connected random graph
leader-ideal         consensus with a virtual leader known to some agents
formation-ideal      formation control with collision avoidance, polygon shape
==================== ==============================================================

Every run writes ``result.nc`` (positions ``q`` and velocities ``p`` with dims
``(time, agent, axis)``; ``q_leader``, ``p_leader`` with dims ``(time, axis)``
where there is a leader; the graph as ``adjacency (agent, neighbor)`` for fixed
graphs or the ``radius`` attribute for proximity graphs; obstacles and shape as
variables; the coordination metrics over time as ``metric_<name>``; parameters as
attributes), ``metrics.json`` (initial and final metrics only), ``figures/trajectories.png``,
``figures/metrics.png`` and ``figures/animation.gif``.

Initial conditions are random but reproducible: they are drawn from
``numpy.random.SeedSequence(seed, spawn_key=(1,))``, with ``seed = DEFAULT_SEED``
(2013) when the run's seed is ``None``; an integer seed also draws the declared
uncertain parameters (the initial spread) from ``SeedSequence(seed)``.
"""

from __future__ import annotations

import json
import math
import pathlib
import time

import numpy as np
import xarray as xr

from ..cooperative import (
    Consensus,
    FlockingAlgorithm2,
    FlockingAlgorithm3,
    Formation,
    LeaderConsensus,
)
from ..cooperative.ideal import compiled_integrator, simulate_ideal
from ..errors import ValidationError, describe
from ..graphs import ProximityTopology, complete, cycle, path, random_connected
from ..metrics.coordination import (
    cohesion_radius,
    consensus_disagreement,
    deviation_energy,
    formation_error,
    leader_tracking_error,
    min_distance,
    relative_connectivity,
    velocity_mismatch,
)
from ..plotting.network import Obstacles, animate_network, plot_metrics, plot_trajectories
from ..potentials import FlockingParams
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

__all__ = [
    "FLOCKING_IDEAL",
    "FLOCKING_OBSTACLES",
    "CONSENSUS_IDEAL",
    "LEADER_IDEAL",
    "FORMATION_IDEAL",
    "DEFAULT_SEED",
    "initial_rng",
    "obstacle_clearance",
]

DEFAULT_SEED = 2013
"""Seed of the initial conditions of a run with ``seed=None``."""

_AXES = ("x", "y")


def initial_rng(seed: int | None) -> np.random.Generator:
    """Generator of the initial conditions: ``SeedSequence(seed or DEFAULT_SEED, spawn_key=(1,))``.

    Independent of the stream ``SeedSequence(seed)`` that draws the uncertain
    parameters (:meth:`~l1coord.scenarios.spec.ScenarioSpec.sampled_values`).
    """
    root = DEFAULT_SEED if seed is None else int(seed)
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=(1,)))


def obstacle_clearance(q, obstacles: Obstacles) -> float | np.ndarray:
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


# ------------------------------------------------------------------------------ shared
def _common_params(
    t_final: float, h: float, record_every: int, frames: int = 120, fps: float = 12.0
) -> dict:
    return {
        "t_final": Param(t_final, "float", "horizon [s]"),
        "h": Param(h, "float", "integration step [s]", our_choice=True),
        "method": Param("rk4", "str", "integrator of the ideal network", choices=("rk4", "euler")),
        "record_every": Param(record_every, "int", "keep every n-th step", our_choice=True),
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


def _grid(n: int, spacing: float, jitter: float, rng: np.random.Generator) -> np.ndarray:
    cols = int(math.ceil(math.sqrt(2 * n)))
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(int(math.ceil(n / cols)))), -1)
    g = g.reshape(-1, 2)[:n].astype(float) * spacing
    g -= g.mean(axis=0)
    return g + rng.uniform(-jitter, jitter, g.shape)


def _n_agents(values: dict, minimum: int) -> int:
    n = values["n_agents"]
    if n < minimum:
        raise ValidationError(describe("n_agents", f"at least {minimum} agents", n))
    return int(n)


def _leader0(values: dict) -> np.ndarray:
    return np.array(
        [
            [values["leader_x"], values["leader_y"]],
            [values["leader_vx"], values["leader_vy"]],
            [values.get("leader_ax", 0.0), values.get("leader_ay", 0.0)],
        ]
    )


def _simulate(law, q0, p0, topology, values, leader):
    kw = dict(topology=topology, leader=leader, method=values["method"], h=values["h"])
    t0 = time.perf_counter()
    compiled_integrator()
    simulate_ideal(law, q0, p0, t_final=values["h"], **kw)  # compile or load from the cache
    t1 = time.perf_counter()
    run = simulate_ideal(
        law, q0, p0, t_final=values["t_final"], record_every=values["record_every"], **kw
    )
    t2 = time.perf_counter()
    return run, {"compile_s": t1 - t0, "simulate_s": t2 - t1}


def _status(run) -> tuple[str, str]:
    if run.status == "ok":
        return "success", ""
    kind = "collision" if run.status == "collision" else "diverged"
    what = (
        "came within the safety distance of a neighbour or an obstacle"
        if kind == "collision"
        else "reached a non-finite state"
    )
    return kind, f"agent {run.agent} {what} at t = {run.time:.6g} s"


def _outcome(
    spec,
    seed,
    values,
    run,
    timing,
    *,
    series: dict,
    finals: dict,
    graph=None,
    radius=None,
    obstacles: Obstacles | None = None,
    shape=None,
    with_leader: bool,
    attrs: dict,
    extra: dict,
) -> ScenarioOutcome:
    n, dim = run.q.shape[1:]
    coords = {
        "time": ("time", run.t, {"units": "s"}),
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
    status, message = _status(run)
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
        "time_reached_s": run.time,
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


def _plot(outcome: ScenarioOutcome, figures_dir) -> list[pathlib.Path]:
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


_OUTPUTS = (
    "result.nc",
    "metrics.json",
    "figures/trajectories.png",
    "figures/metrics.png",
    "figures/animation.gif",
)


def _failed(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]] | None:
    if outcome.status != "success":
        return [("run completes", f"{outcome.status}: {outcome.message}", False)]
    return None


def _check(desc: str, value: float, passed: bool, fmt: str = ".3g") -> tuple[str, str, bool]:
    return desc, format(value, fmt), bool(passed)


# ------------------------------------------------------------------------------ flocking
def _flocking_params(values: dict) -> FlockingParams:
    return FlockingParams(
        eps=values["eps"],
        a=values["a"],
        b=values["b"],
        h_alpha=values["h_alpha"],
        d=values["d"],
        c1=values["c1"],
    )


def _flocking_series(run, prm: FlockingParams, obstacles=None) -> dict:
    lead = run.leader
    dim = run.q.shape[2]
    s = {
        "velocity_mismatch": velocity_mismatch(run.p),
        "deviation_energy": deviation_energy(run.q, prm.d, prm.r),
        "relative_connectivity": relative_connectivity(run.q, r=prm.r),
        "cohesion_radius": cohesion_radius(run.q),
        "min_distance": min_distance(run.q),
        "leader_centroid_error": leader_tracking_error(run.q, lead[:, :dim], mode="centroid"),
        "leader_velocity_error": leader_tracking_error(run.p, lead[:, dim : 2 * dim], mode="max"),
    }
    if obstacles is not None:
        s["obstacle_clearance"] = obstacle_clearance(run.q, obstacles)
    return s


def _finals(series: dict) -> dict:
    out = {k: float(np.asarray(v)[-1]) for k, v in series.items()}
    if "min_distance" in series:
        out["min_distance_over_run"] = float(np.min(series["min_distance"]))
    if "obstacle_clearance" in series:
        out["obstacle_clearance_over_run"] = float(np.min(series["obstacle_clearance"]))
    return out


_FLOCK_COMMON = {
    "eps": Param(0.1, "float", "sigma-norm parameter epsilon (Olfati-Saber standard)"),
    "a": Param(5.0, "float", "phi parameter a (0 < a <= b)"),
    "b": Param(5.0, "float", "phi parameter b"),
    "h_alpha": Param(0.2, "float", "bump parameter h of the alpha-agents"),
    "d": Param(7.0, "float", "desired inter-agent distance d (r = 1.2 d, d' = 0.6 d, r' = 1.2 d')"),
    "c1": Param(
        0.1,
        "float",
        "navigational gain c1 (c2 = 2 sqrt(c1)); 0.1, below the "
        "FlockingParams default 0.2, because with tens of agents the pull of all to "
        "one point at 0.2 squeezes pairs onto each other from many initial conditions",
        our_choice=True,
    ),
    "leader_x": Param(
        0.0, "float", "virtual leader initial x (agents start centred on the origin)"
    ),
    "leader_y": Param(0.0, "float", "virtual leader initial y"),
    "leader_vx": Param(1.0, "float", "virtual leader velocity x [1/s]", our_choice=True),
    "leader_vy": Param(0.5, "float", "virtual leader velocity y [1/s]", our_choice=True),
}


def run_flocking_ideal(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``flocking-ideal``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = _n_agents(values, 2)
    prm = _flocking_params(values)
    q0 = _grid(n, values["spacing"], values["jitter"], rng)
    p0 = rng.uniform(-values["speed"], values["speed"], q0.shape)
    law = FlockingAlgorithm2(prm)
    run, timing = _simulate(law, q0, p0, ProximityTopology(prm.r), values, _leader0(values))
    series = _flocking_series(run, prm)
    return _outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=_finals(series),
        radius=prm.r,
        with_leader=True,
        attrs={
            "law": "Olfati-Saber Algorithm 2",
            "d": prm.d,
            "r": prm.r,
            "c1": prm.c1,
            "c2": prm.c2,
            "eps": prm.eps,
        },
        extra={"log": ("velocity_mismatch", "leader_centroid_error", "leader_velocity_error")},
    )


def checks_flocking(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties of a flocking run (Olfati-Saber 2006, Theorem 3 and section VIII)."""
    bad = _failed(outcome)
    if bad:
        return bad
    m = outcome.metrics
    f, i = m["final"], m["initial"]
    d = outcome.spec["d"]
    out = [
        _check(
            "proximity graph connected at the end (relative connectivity = 1)",
            f["relative_connectivity"],
            f["relative_connectivity"] == 1.0,
        ),
        _check(
            "velocity mismatch fell below 1e-3 and 1e-3 of its initial value",
            f["velocity_mismatch"],
            f["velocity_mismatch"] < 1e-3 * max(1.0, i["velocity_mismatch"]),
        ),
        _check(
            "deviation energy at the end below 1 (r.m.s. spacing error < 1 for d = 7)",
            f["deviation_energy"],
            f["deviation_energy"] < 1.0,
        ),
        _check(
            "minimum inter-agent distance over the run above d/4 (no near collision)",
            f["min_distance_over_run"],
            f["min_distance_over_run"] > 0.25 * d,
        ),
        _check(
            "flock centre tracks the leader: ||q_bar - q_r|| < 0.05 at the end",
            f["leader_centroid_error"],
            f["leader_centroid_error"] < 0.05,
        ),
        _check(
            "every velocity matches the leader's: max ||p_i - p_r|| < 0.05 at the end",
            f["leader_velocity_error"],
            f["leader_velocity_error"] < 0.05,
        ),
    ]
    if "obstacle_clearance_over_run" in f:
        out.append(
            _check(
                "obstacle clearance over the run above 0 (no agent enters an obstacle)",
                f["obstacle_clearance_over_run"],
                f["obstacle_clearance_over_run"] > 0,
            )
        )
    return out


FLOCKING_IDEAL = ScenarioSpec(
    id="flocking-ideal",
    title="Flocking of ideal agents with a virtual leader (Olfati-Saber Algorithm 2)",
    chapter="6",
    figures=(),
    equations=("Olfati-Saber (2006) eqs. (8), (10), (15)-(16), (24)",),
    reproduces="50 ideal agents from a jittered grid with random velocities form a connected "
    "quasi alpha-lattice that moves with the virtual leader",
    params={
        "n_agents": Param(50, "int", "number of agents"),
        "spacing": Param(5.0, "float", "initial grid spacing", our_choice=True),
        "jitter": Param(
            1.5, "float", "initial positions: grid + uniform(-jitter, jitter)", our_choice=True
        ),
        "speed": Param(
            2.0, "float", "initial velocities uniform(-speed, speed) per axis", our_choice=True
        ),
        **_FLOCK_COMMON,
        **_common_params(60.0, 0.01, 10),
    },
    runner=run_flocking_ideal,
    plotter=_plot,
    outputs=_OUTPUTS,
    uncertain=(
        UncertainParameter(
            "jitter", "uniform", 0.5, 2.0, "initial spread around the grid (our choice)"
        ),
    ),
    checks=checks_flocking,
    notes=(
        "Standard parameters of Olfati-Saber (2006), section VIII; c1 = 0.1 and "
        "c2 = 2 sqrt(c1) are our choice: at c1 = 0.2, three of four seeded 50-agent "
        "runs ended with a pair of agents on top of each other (the alpha potential is "
        "finite at zero distance).",
    ),
    quick={"n_agents": 20, "t_final": 30.0, "h": 0.02, "record_every": 10, "animation_frames": 12},
)


def _obstacles(values: dict) -> Obstacles:
    sph = np.asarray(values["spheres"], dtype=float)
    if sph.size % 3:
        raise ValidationError(describe("spheres", "triples x, y, radius", list(sph)))
    sph = sph.reshape(-1, 3)
    w = values["corridor_half_width"]
    if w < 0:
        raise ValidationError(describe("corridor_half_width", "a width >= 0 (0: no walls)", w))
    walls = np.array([[0.0, -w], [0.0, w]]) if w > 0 else np.zeros((0, 2))
    normals = np.array([[0.0, 1.0], [0.0, -1.0]]) if w > 0 else np.zeros((0, 2))
    return Obstacles(sph[:, :2], sph[:, 2], walls, normals)


def run_flocking_obstacles(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``flocking-obstacles``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = _n_agents(values, 2)
    prm = _flocking_params(values)
    obs = _obstacles(values)
    q0 = _grid(n, values["spacing"], values["jitter"], rng)
    p0 = np.zeros_like(q0)
    law = FlockingAlgorithm3(
        prm,
        sphere_centres=obs.sphere_centres if obs.sphere_radii.size else None,
        sphere_radii=obs.sphere_radii if obs.sphere_radii.size else None,
        wall_points=obs.wall_points if obs.wall_points.size else None,
        wall_normals=obs.wall_normals if obs.wall_points.size else None,
        c1_beta=values["c1_beta"],
        c2_beta=2.0 * math.sqrt(values["c1_beta"]),
    )
    run, timing = _simulate(law, q0, p0, ProximityTopology(prm.r), values, _leader0(values))
    series = _flocking_series(run, prm, obs)
    return _outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=_finals(series),
        radius=prm.r,
        obstacles=obs,
        with_leader=True,
        attrs={
            "law": "Olfati-Saber Algorithm 3",
            "d": prm.d,
            "r": prm.r,
            "d_beta": prm.d_beta,
            "r_beta": prm.r_beta,
            "c1": prm.c1,
            "c2": prm.c2,
            "c1_beta": law.c1_beta,
            "c2_beta": law.c2_beta,
        },
        extra={"log": ("velocity_mismatch", "leader_centroid_error", "leader_velocity_error")},
    )


def checks_obstacles(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Expected properties of ``flocking-obstacles``: no agent enters an obstacle, the flock
    passes."""
    bad = _failed(outcome)
    if bad:
        return bad
    f = outcome.metrics["final"]
    spec = outcome.spec
    sph = np.asarray(spec["spheres"], dtype=float).reshape(-1, 3)
    q_end = outcome.dataset["q"].values[-1]
    beyond = float(q_end[:, 0].min() - (sph[:, 0] + sph[:, 2]).max()) if sph.size else 0.0
    return [
        _check(
            "obstacle clearance over the run above 0.5 (no agent reaches an obstacle)",
            f["obstacle_clearance_over_run"],
            f["obstacle_clearance_over_run"] > 0.5,
        ),
        _check(
            "minimum inter-agent distance over the run above d/4 (no collision)",
            f["min_distance_over_run"],
            f["min_distance_over_run"] > 0.25 * spec["d"],
        ),
        _check("every agent ends past the last ball (x beyond its far side)", beyond, beyond > 0),
        _check(
            "flock centre within 2 d of the leader at the end",
            f["leader_centroid_error"],
            f["leader_centroid_error"] < 2 * spec["d"],
        ),
    ]


FLOCKING_OBSTACLES = ScenarioSpec(
    id="flocking-obstacles",
    title="Flocking with obstacle avoidance (Olfati-Saber Algorithm 3)",
    chapter="6",
    figures=(),
    equations=("Olfati-Saber (2006) eqs. (56)-(59)",),
    reproduces="a flock follows a virtual leader along a corridor (two walls) past balls, "
    "without any agent reaching an obstacle",
    params={
        "n_agents": Param(30, "int", "number of agents"),
        "spacing": Param(6.0, "float", "initial grid spacing", our_choice=True),
        "jitter": Param(
            1.0, "float", "initial positions: grid + uniform(-jitter, jitter)", our_choice=True
        ),
        "spheres": Param(
            (40.0, 4.0, 5.0, 70.0, -5.0, 4.0),
            "floats",
            "balls as triples x, y, radius",
            our_choice=True,
        ),
        "corridor_half_width": Param(
            22.0, "float", "walls at y = -w and y = +w (0: none)", our_choice=True
        ),
        "c1_beta": Param(
            10.0, "float", "obstacle gain c1_beta (c2_beta = 2 sqrt(c1_beta))", our_choice=True
        ),
        **_FLOCK_COMMON,
        "leader_vy": Param(0.0, "float", "virtual leader velocity y [1/s]", our_choice=True),
        **_common_params(110.0, 0.01, 20),
    },
    runner=run_flocking_obstacles,
    plotter=_plot,
    outputs=_OUTPUTS,
    uncertain=(
        UncertainParameter(
            "jitter", "uniform", 0.5, 1.5, "initial spread around the grid (our choice)"
        ),
    ),
    checks=checks_obstacles,
    notes=(
        "Obstacle layout, corridor and beta gains are our choice; the beta-agents are "
        "Olfati-Saber's (section VII).",
    ),
    quick={
        "n_agents": 9,
        "t_final": 40.0,
        "h": 0.02,
        "record_every": 10,
        "spheres": (18.0, 2.0, 3.0),
        "corridor_half_width": 14.0,
        "animation_frames": 12,
    },
)


# ------------------------------------------------------------------------------ consensus
def _fixed_graph(values: dict, n: int):
    kind = values["graph"]
    if kind == "random":
        return random_connected(
            n, values["edge_probability"], np.random.SeedSequence(values["graph_seed"])
        )
    return {"cycle": cycle, "path": path, "complete": complete}[kind](n)


_GRAPH = {
    "graph": Param(
        "random",
        "str",
        "communication graph (undirected)",
        choices=("random", "cycle", "path", "complete"),
        our_choice=True,
    ),
    "edge_probability": Param(
        0.2,
        "float",
        "random graph: extra-edge probability (a random spanning tree keeps it connected)",
        our_choice=True,
    ),
    "graph_seed": Param(7, "int", "random graph: seed of its SeedSequence", our_choice=True),
}


def run_consensus_ideal(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``consensus-ideal``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = _n_agents(values, 2)
    g = _fixed_graph(values, n)
    q0 = rng.normal(scale=values["spread"], size=(n, 2))
    p0 = rng.normal(scale=values["speed"], size=(n, 2))
    law = Consensus(gamma=values["gamma"])
    run, timing = _simulate(law, q0, p0, g, values, None)
    target_q = q0.mean(axis=0) + run.t[:, None] * p0.mean(axis=0)
    series = {
        "position_disagreement": consensus_disagreement(run.q),
        "velocity_disagreement": consensus_disagreement(run.p),
        "distance_to_moving_average": leader_tracking_error(run.q, target_q, mode="max"),
        "average_drift": np.linalg.norm(run.q.mean(axis=1) - target_q, axis=1),
    }
    finals = _finals(series)
    finals["average_drift_over_run"] = float(series["average_drift"].max())
    finals["position_scale"] = float(np.abs(q0).max() + run.t[-1] * np.abs(p0).max())
    lam = np.linalg.eigvalsh(g.laplacian())
    finals["slowest_modal_rate"] = float(law.modal_rates(lam).min())
    return _outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=finals,
        graph=g,
        with_leader=False,
        attrs={"law": "second-order consensus", "gamma": law.gamma},
        extra={"log": tuple(series)},
    )


def checks_consensus(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Consensus to the moving average ``mean q(0) + t mean p(0)``, ``mean p(0)`` (ch. 7)."""
    bad = _failed(outcome)
    if bad:
        return bad
    f, i = outcome.metrics["final"], outcome.metrics["initial"]
    return [
        _check(
            "position disagreement fell by a factor 1e4",
            f["position_disagreement"] / i["position_disagreement"],
            f["position_disagreement"] < 1e-4 * i["position_disagreement"],
        ),
        _check(
            "velocity disagreement fell by a factor 1e4",
            f["velocity_disagreement"] / i["velocity_disagreement"],
            f["velocity_disagreement"] < 1e-4 * i["velocity_disagreement"],
        ),
        _check(
            "every agent within 1e-3 of mean q(0) + t mean p(0) at the end",
            f["distance_to_moving_average"],
            f["distance_to_moving_average"] < 1e-3,
        ),
        _check(
            "the average moves exactly as mean q(0) + t mean p(0) (rounding only)",
            f["average_drift_over_run"],
            f["average_drift_over_run"] < 1e-10 * max(1.0, f["position_scale"]),
        ),
    ]


CONSENSUS_IDEAL = ScenarioSpec(
    id="consensus-ideal",
    title="Second-order consensus of ideal agents",
    chapter="7",
    figures=(),
    equations=("u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j))",),
    reproduces="on a connected undirected graph all agents reach mean q(0) + t mean p(0) "
    "and mean p(0)",
    params={
        "n_agents": Param(20, "int", "number of agents"),
        **_GRAPH,
        "gamma": Param(1.5, "float", "velocity gain gamma", our_choice=True),
        "spread": Param(5.0, "float", "initial positions N(0, spread^2) per axis", our_choice=True),
        "speed": Param(1.0, "float", "initial velocities N(0, speed^2) per axis", our_choice=True),
        **_common_params(80.0, 0.01, 20),
    },
    runner=run_consensus_ideal,
    plotter=_plot,
    outputs=_OUTPUTS,
    uncertain=(
        UncertainParameter(
            "spread", "uniform", 2.0, 8.0, "initial spread of the positions (our choice)"
        ),
    ),
    checks=checks_consensus,
    quick={
        "n_agents": 8,
        "edge_probability": 0.4,
        "t_final": 30.0,
        "h": 0.02,
        "record_every": 10,
        "animation_frames": 12,
    },
)


def run_leader_ideal(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``leader-ideal``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = _n_agents(values, 2)
    g = _fixed_graph(values, n)
    k = values["informed"]
    if not 1 <= k <= n:
        raise ValidationError(describe("informed", f"1 to n_agents = {n} informed agents", k))
    b = np.zeros(n)
    b[np.linspace(0, n - 1, k).round().astype(int)] = values["pinning_gain"]
    q0 = rng.normal(scale=values["spread"], size=(n, 2))
    p0 = rng.normal(scale=values["speed"], size=(n, 2))
    law = LeaderConsensus(gamma=values["gamma"], b=b)
    run, timing = _simulate(law, q0, p0, g, values, _leader0(values))
    series = {
        "leader_position_error": leader_tracking_error(run.q, run.leader[:, :2], mode="max"),
        "leader_velocity_error": leader_tracking_error(run.p, run.leader[:, 2:4], mode="max"),
        "position_disagreement": consensus_disagreement(run.q),
    }
    finals = _finals(series)
    mu = np.linalg.eigvalsh(g.laplacian() + np.diag(b))
    finals["slowest_rate"] = float(min(-np.roots([1.0, law.gamma * m, m]).real.max() for m in mu))
    return _outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=finals,
        graph=g,
        with_leader=True,
        attrs={
            "law": "consensus with a virtual leader",
            "gamma": law.gamma,
            "informed_agents": np.flatnonzero(b).tolist(),
            "pinning_gain": values["pinning_gain"],
        },
        extra={"log": tuple(series)},
    )


def checks_leader(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Leader tracking: ``q_i -> q_0``, ``p_i -> p_0`` for every agent (ch. 7)."""
    bad = _failed(outcome)
    if bad:
        return bad
    f, i = outcome.metrics["final"], outcome.metrics["initial"]
    return [
        _check(
            "max ||q_i - q_0|| fell by a factor 1e4",
            f["leader_position_error"] / i["leader_position_error"],
            f["leader_position_error"] < 1e-4 * i["leader_position_error"],
        ),
        _check(
            "max ||p_i - p_0|| below 1e-3 at the end",
            f["leader_velocity_error"],
            f["leader_velocity_error"] < 1e-3,
        ),
    ]


LEADER_IDEAL = ScenarioSpec(
    id="leader-ideal",
    title="Consensus with a virtual leader known to some agents",
    chapter="7",
    figures=(),
    equations=(
        "u_i = a_0 - sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j)) "
        "- b_i ((q_i - q_0) + gamma (p_i - p_0))",
    ),
    reproduces="every agent reaches the accelerating virtual leader although only a few "
    "agents know it",
    params={
        "n_agents": Param(12, "int", "number of agents"),
        **_GRAPH,
        "edge_probability": Param(
            0.25, "float", "random graph: extra-edge probability", our_choice=True
        ),
        "informed": Param(
            2, "int", "number of informed agents (evenly spread indices)", our_choice=True
        ),
        "pinning_gain": Param(2.0, "float", "b_i of the informed agents", our_choice=True),
        "gamma": Param(2.0, "float", "velocity gain gamma", our_choice=True),
        "spread": Param(5.0, "float", "initial positions N(0, spread^2) per axis", our_choice=True),
        "speed": Param(1.0, "float", "initial velocities N(0, speed^2) per axis", our_choice=True),
        "leader_x": Param(0.0, "float", "leader initial x"),
        "leader_y": Param(0.0, "float", "leader initial y"),
        "leader_vx": Param(1.0, "float", "leader initial velocity x [1/s]", our_choice=True),
        "leader_vy": Param(0.0, "float", "leader initial velocity y [1/s]", our_choice=True),
        "leader_ax": Param(0.0, "float", "leader acceleration x [1/s^2]", our_choice=True),
        "leader_ay": Param(0.05, "float", "leader acceleration y [1/s^2]", our_choice=True),
        **_common_params(100.0, 0.01, 20),
    },
    runner=run_leader_ideal,
    plotter=_plot,
    outputs=_OUTPUTS,
    uncertain=(
        UncertainParameter(
            "spread", "uniform", 2.0, 8.0, "initial spread of the positions (our choice)"
        ),
    ),
    checks=checks_leader,
    quick={
        "n_agents": 6,
        "graph": "complete",
        "t_final": 25.0,
        "h": 0.02,
        "record_every": 10,
        "animation_frames": 12,
    },
)


# ------------------------------------------------------------------------------ formation
def _polygon(n: int, radius: float) -> np.ndarray:
    ang = 2 * np.pi * np.arange(n) / n
    return radius * np.stack([np.cos(ang), np.sin(ang)], 1)


def run_formation_ideal(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``formation-ideal``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = _n_agents(values, 3)
    shape = _polygon(n, values["formation_radius"])
    law = Formation(
        shape,
        k_f=values["k_f"],
        k_v=values["k_v"],
        detection_radius=values["detection_radius"],
        safety_radius=values["safety_radius"],
        k_c=values["k_c"],
        k_d=values["k_d"],
    )
    g = _fixed_graph(values, n)
    q0 = (
        shape
        + np.array([values["offset_x"], values["offset_y"]])
        + rng.uniform(-values["spread"], values["spread"], shape.shape)
    )
    p0 = rng.normal(scale=values["speed"], size=shape.shape)
    run, timing = _simulate(law, q0, p0, g, values, _leader0(values))
    series = {
        "formation_error": formation_error(run.q, shape),
        "min_distance": min_distance(run.q),
        "leader_velocity_error": leader_tracking_error(run.p, run.leader[:, 2:4], mode="max"),
    }
    return _outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=_finals(series),
        graph=g,
        shape=shape,
        with_leader=True,
        attrs={
            "law": "formation with collision avoidance",
            "k_f": law.k_f,
            "k_v": law.k_v,
            "k_d": law.k_d,
            "k_c": law.k_c,
            "detection_radius": law.detection_radius,
            "safety_radius": law.safety_radius,
        },
        extra={"log": ("formation_error", "leader_velocity_error")},
    )


def checks_formation(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Formation error -> 0, no pair within the safety radius, velocities -> the leader's
    (ch. 8)."""
    bad = _failed(outcome)
    if bad:
        return bad
    f, i = outcome.metrics["final"], outcome.metrics["initial"]
    r_s = outcome.spec["safety_radius"]
    return [
        _check(
            "formation error fell by a factor 1e4",
            f["formation_error"] / i["formation_error"],
            f["formation_error"] < 1e-4 * i["formation_error"],
        ),
        _check(
            f"minimum inter-agent distance over the run above the safety radius {r_s}",
            f["min_distance_over_run"],
            f["min_distance_over_run"] > r_s,
        ),
        _check(
            "max ||p_i - p_0|| below 1e-3 at the end",
            f["leader_velocity_error"],
            f["leader_velocity_error"] < 1e-3,
        ),
    ]


FORMATION_IDEAL = ScenarioSpec(
    id="formation-ideal",
    title="Formation control with collision avoidance of ideal agents",
    chapter="8",
    figures=(),
    equations=(
        "V = sum_(ij in E_f) k_f/2 ||q_i - q_j - delta_ij||^2 + k_c sum_(i<j) V_col",
        "u_i = -grad_(q_i) V - k_v sum_j a_ij (p_i - p_j) + a_0 - k_d (p_i - p_0)",
    ),
    reproduces="agents released near a regular polygon settle into it and move with the "
    "leader's velocity, never closer than the safety radius",
    params={
        "n_agents": Param(6, "int", "number of agents (vertices of the regular polygon)"),
        "formation_radius": Param(
            4.0, "float", "circumradius of the desired polygon", our_choice=True
        ),
        **_GRAPH,
        "graph": Param(
            "cycle",
            "str",
            "formation graph (undirected)",
            choices=("random", "cycle", "path", "complete"),
            our_choice=True,
        ),
        "k_f": Param(1.0, "float", "formation gain k_f", our_choice=True),
        "k_v": Param(1.0, "float", "velocity-agreement gain k_v", our_choice=True),
        "k_d": Param(0.5, "float", "damping relative to the leader velocity k_d", our_choice=True),
        "k_c": Param(1.0, "float", "collision-avoidance gain k_c", our_choice=True),
        "detection_radius": Param(2.0, "float", "avoidance detection radius R", our_choice=True),
        "safety_radius": Param(0.5, "float", "safety radius r_s", our_choice=True),
        "offset_x": Param(10.0, "float", "initial displacement of the group, x", our_choice=True),
        "offset_y": Param(-3.0, "float", "initial displacement of the group, y", our_choice=True),
        "spread": Param(
            1.0,
            "float",
            "initial positions: shape + offset + uniform(-spread, spread)",
            our_choice=True,
        ),
        "speed": Param(1.0, "float", "initial velocities N(0, speed^2) per axis", our_choice=True),
        "leader_x": Param(0.0, "float", "leader initial x"),
        "leader_y": Param(0.0, "float", "leader initial y"),
        "leader_vx": Param(0.5, "float", "leader velocity x [1/s]", our_choice=True),
        "leader_vy": Param(0.25, "float", "leader velocity y [1/s]", our_choice=True),
        **_common_params(40.0, 0.01, 10),
    },
    runner=run_formation_ideal,
    plotter=_plot,
    outputs=_OUTPUTS,
    uncertain=(
        UncertainParameter(
            "spread", "uniform", 0.2, 1.2, "initial deviation from the shape (our choice)"
        ),
    ),
    checks=checks_formation,
    notes=(
        "Potentials can stop at local minima; convergence is claimed from the stated "
        "initial conditions (shape + offset + spread <= 1.2 for the default polygon).",
    ),
    quick={"t_final": 30.0, "h": 0.02, "record_every": 10, "animation_frames": 12},
)
