"""Ideal-network flocking scenarios: ``flocking-ideal`` and ``flocking-obstacles``.

Olfati-Saber's (2006) Algorithm 2 (flocking with a virtual leader) and Algorithm 3 (balls and
corridor walls as beta-agents) on ideal agents (dissertation ch. 6); see
:mod:`l1coord.scenarios.ideal`.
"""

from __future__ import annotations

import math

import numpy as np

from ..cooperative import (
    FlockingAlgorithm2,
    FlockingAlgorithm3,
)
from ..cooperative.ideal import IdealRun
from ..errors import ValidationError, describe
from ..graphs import ProximityTopology
from ..metrics.coordination import (
    cohesion_radius,
    deviation_energy,
    leader_tracking_error,
    min_distance,
    relative_connectivity,
    velocity_mismatch,
)
from ..plotting.network import Obstacles
from ..potentials import FlockingParams
from .ideal_network import (
    OUTPUTS,
    build_outcome,
    check,
    failed_checks,
    final_values,
    obstacle_clearance,
    plot_outcome,
    run_params,
    simulate_network,
)
from .network import grid_positions, initial_rng, leader_state, n_agents
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

__all__ = ["FLOCKING_IDEAL", "FLOCKING_OBSTACLES"]


def _flocking_params(values: dict) -> FlockingParams:
    return FlockingParams(
        eps=values["eps"],
        a=values["a"],
        b=values["b"],
        h_alpha=values["h_alpha"],
        d=values["d"],
        c1=values["c1"],
    )


def _flocking_series(
    run: IdealRun, prm: FlockingParams, obstacles: Obstacles | None = None
) -> dict[str, np.ndarray]:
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
    n = n_agents(values, 2)
    prm = _flocking_params(values)
    q0 = grid_positions(n, values["spacing"], values["jitter"], rng, aspect=2.0)
    p0 = rng.uniform(-values["speed"], values["speed"], q0.shape)
    law = FlockingAlgorithm2(prm)
    run, timing = simulate_network(
        law, q0, p0, ProximityTopology(prm.r), values, leader_state(values)
    )
    series = _flocking_series(run, prm)
    return build_outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=final_values(series),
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
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    f, i = m["final"], m["initial"]
    d = outcome.spec["d"]
    out = [
        check(
            "proximity graph connected at the end (relative connectivity = 1)",
            f["relative_connectivity"],
            f["relative_connectivity"] == 1.0,
        ),
        check(
            "velocity mismatch fell below 1e-3 and 1e-3 of its initial value",
            f["velocity_mismatch"],
            f["velocity_mismatch"] < 1e-3 * max(1.0, i["velocity_mismatch"]),
        ),
        check(
            "deviation energy at the end below 1 (r.m.s. spacing error < 1 for d = 7)",
            f["deviation_energy"],
            f["deviation_energy"] < 1.0,
        ),
        check(
            "minimum inter-agent distance over the run above d/4 (no near collision)",
            f["min_distance_over_run"],
            f["min_distance_over_run"] > 0.25 * d,
        ),
        check(
            "flock centre tracks the leader: ||q_bar - q_r|| < 0.05 at the end",
            f["leader_centroid_error"],
            f["leader_centroid_error"] < 0.05,
        ),
        check(
            "every velocity matches the leader's: max ||p_i - p_r|| < 0.05 at the end",
            f["leader_velocity_error"],
            f["leader_velocity_error"] < 0.05,
        ),
    ]
    if "obstacle_clearance_over_run" in f:
        out.append(
            check(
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
        **run_params(60.0, 0.01, 10),
    },
    runner=run_flocking_ideal,
    plotter=plot_outcome,
    outputs=OUTPUTS,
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
    n = n_agents(values, 2)
    prm = _flocking_params(values)
    obs = _obstacles(values)
    q0 = grid_positions(n, values["spacing"], values["jitter"], rng, aspect=2.0)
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
    run, timing = simulate_network(
        law, q0, p0, ProximityTopology(prm.r), values, leader_state(values)
    )
    series = _flocking_series(run, prm, obs)
    return build_outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=final_values(series),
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
    bad = failed_checks(outcome)
    if bad:
        return bad
    f = outcome.metrics["final"]
    spec = outcome.spec
    sph = np.asarray(spec["spheres"], dtype=float).reshape(-1, 3)
    q_end = outcome.dataset["q"].values[-1]
    beyond = float(q_end[:, 0].min() - (sph[:, 0] + sph[:, 2]).max()) if sph.size else 0.0
    return [
        check(
            "obstacle clearance over the run above 0.5 (no agent reaches an obstacle)",
            f["obstacle_clearance_over_run"],
            f["obstacle_clearance_over_run"] > 0.5,
        ),
        check(
            "minimum inter-agent distance over the run above d/4 (no collision)",
            f["min_distance_over_run"],
            f["min_distance_over_run"] > 0.25 * spec["d"],
        ),
        check("every agent ends past the last ball (x beyond its far side)", beyond, beyond > 0),
        check(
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
        **run_params(110.0, 0.01, 20),
    },
    runner=run_flocking_obstacles,
    plotter=plot_outcome,
    outputs=OUTPUTS,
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
