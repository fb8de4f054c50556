"""Ideal-network formation scenario ``formation-ideal``.

Formation control with collision avoidance on ideal agents, a regular polygon as the shape
(dissertation ch. 8); see :mod:`l1coord.scenarios.ideal`.
"""

from __future__ import annotations

import numpy as np

from ..metrics.coordination import (
    formation_error,
    leader_tracking_error,
    min_distance,
)
from .ideal_network import (
    GRAPH_PARAMS,
    OUTPUTS,
    build_outcome,
    check,
    failed_checks,
    final_values,
    plot_outcome,
    run_params,
    simulate_network,
)
from .network import fixed_graph, formation_law, initial_rng, leader_state, n_agents, polygon_shape
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

__all__ = ["FORMATION_IDEAL"]


def run_formation_ideal(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``formation-ideal``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = n_agents(values, 3)
    shape = polygon_shape(n, values["formation_radius"])
    law = formation_law(shape, values)
    g = fixed_graph(values, n)
    q0 = (
        shape
        + np.array([values["offset_x"], values["offset_y"]])
        + rng.uniform(-values["spread"], values["spread"], shape.shape)
    )
    p0 = rng.normal(scale=values["speed"], size=shape.shape)
    run, timing = simulate_network(law, q0, p0, g, values, leader_state(values))
    series = {
        "formation_error": formation_error(run.q, shape),
        "min_distance": min_distance(run.q),
        "leader_velocity_error": leader_tracking_error(run.p, run.leader[:, 2:4], mode="max"),
    }
    return build_outcome(
        spec,
        seed,
        values,
        run,
        timing,
        series=series,
        finals=final_values(series),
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
    bad = failed_checks(outcome)
    if bad:
        return bad
    f, i = outcome.metrics["final"], outcome.metrics["initial"]
    r_s = outcome.spec["safety_radius"]
    return [
        check(
            "formation error fell by a factor 1e4",
            f["formation_error"] / i["formation_error"],
            f["formation_error"] < 1e-4 * i["formation_error"],
        ),
        check(
            f"minimum inter-agent distance over the run above the safety radius {r_s}",
            f["min_distance_over_run"],
            f["min_distance_over_run"] > r_s,
        ),
        check(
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
        **GRAPH_PARAMS,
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
        **run_params(40.0, 0.01, 10),
    },
    runner=run_formation_ideal,
    plotter=plot_outcome,
    outputs=OUTPUTS,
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
