"""Scenario ``ch8-formation``: formation control with collision avoidance on the chapter-5
framework.

Ideal agents run the formation law of dissertation chapter 8
(:class:`~l1coord.cooperative.Formation`)::

    V = sum_(ij in E_f) k_f/2 ||q_i - q_j - delta_ij||^2 + k_c sum_(i<j) V_col(||q_i - q_j||)
    V_col(s) = (min(0, (s^2 - R^2)/(s^2 - r_s^2)))^2                (s > r_s)
    u_i = -grad_(q_i) V - k_v sum_j a_ij (p_i - p_j) + a_0 - k_d (p_i - p_0)

with the desired shape a regular polygon of radius ``shape_radius``, the
formation graph a cycle with chords to the second neighbours, and a virtual
leader that sets the group's velocity (``k_d`` term).  Potentials can stop at
local minima, so the run starts from stated initial conditions: the shape
rotated by ``initial_rotation_deg`` about its centre (every agent must pass its
neighbours' paths; at 90 degrees the shape contracts to ``1/sqrt 2`` of its size
half-way, inside the detection radius ``R``, so the avoidance term acts), plus
a seeded jitter.  Ideal agents never come closer than ``r_s`` (a closer pair
stops the run as a collision); real agents stay within their tracking bound of
that.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..graphs import FixedTopology
from ..metrics import formation_error, leader_tracking_error, min_distance
from ..plotting.framework import plot_framework_outcome
from .framework_scenarios import (
    OUTPUTS,
    TRACKER_NOTE,
    UNCERTAIN_GROUP,
    NetworkSetup,
    check,
    deviation_checks,
    failed_checks,
    group_params,
    make_agents,
    run_trackers,
    tracker_params,
    tracking_checks,
)
from .network import formation_law, initial_rng, n_agents, polygon_shape
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = ["CH8_FORMATION", "formation_graph"]


def formation_graph(n: int) -> FixedTopology:
    """Undirected cycle with chords to second neighbours (``i ~ i +- 1, i +- 2 mod n``)."""
    A = np.zeros((n, n))
    for i in range(n):
        for s in (1, 2):
            j = (i + s) % n
            if j != i:
                A[i, j] = A[j, i] = 1.0
    return FixedTopology(A)


def run_formation(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch8-formation``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    n = n_agents(values, 3)
    c = polygon_shape(n, values["shape_radius"])
    law = formation_law(c, values)
    g = formation_graph(n)
    rng = initial_rng(seed)
    th = math.radians(values["initial_rotation_deg"])
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    q0 = c @ rot.T + rng.uniform(-values["jitter"], values["jitter"], c.shape)
    p0 = np.zeros_like(q0)
    leader = np.array([[0.0, 0.0], [values["leader_vx"], values["leader_vy"]], [0.0, 0.0]])

    def series(t, q, v, lq, lp, agents=None):
        return {
            "formation_error": formation_error(q, c if agents is None else c[agents]),
            "min_distance": min_distance(q),
            "velocity_error_to_leader": leader_tracking_error(v, lp, mode="max"),
        }

    setup = NetworkSetup(
        law=law,
        topology=g,
        agents=tuple(make_agents(values, "affine", n, seed)),
        q0=q0,
        p0=p0,
        leader=leader,
        series=series,
        adjacency=g.adjacency,
        attrs={
            "law": "formation with collision avoidance",
            "safety_radius": law.safety_radius,
            "detection_radius": law.detection_radius,
        },
    )
    out = run_trackers(spec, seed, values, setup, progress=progress)
    out.extra["log"] = ("formation_error", "velocity_error_to_leader")
    out.metrics["initial_formation_error"] = float(formation_error(q0, c))
    out.metrics["safety_radius"] = law.safety_radius
    out.metrics["detection_radius"] = law.detection_radius
    return out


#: Thresholds [m]: L1 within FORM_TOL of the ideal final formation error; the
#: nominal baseline beyond FORM_DEGRADE (its heterogeneous steady offsets).
FORM_TOL = 0.01
FORM_DEGRADE = 0.02


def checks_formation(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Ideal formation reached without collision; real agents stay clear of ``r_s`` minus their
    bound."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    ideal = m["coordination"]["ideal"]
    r_s = m["safety_radius"]
    e0 = m["initial_formation_error"]
    l1 = m["coordination"]["l1"]
    eps = m["tracking"]["l1"]["max_tracking_error"]
    return [
        check(
            "ideal network: formation error below 1 % of its initial value",
            ideal["formation_error"],
            ideal["formation_error"] < 0.01 * e0,
        ),
        check(
            "ideal network: minimum distance over the run above r_s",
            ideal["min_distance_over_run"],
            ideal["min_distance_over_run"] > r_s,
        ),
        check(
            "ideal network: collision avoidance acted (minimum distance below R)",
            ideal["min_distance_over_run"],
            ideal["min_distance_over_run"] < m["detection_radius"],
        ),
        check(
            "L1: real minimum distance over the run above r_s - 2 max ||q_i - q_i^id||",
            l1["min_distance_over_run"] - (r_s - 2 * eps),
            l1["min_distance_over_run"] > r_s - 2 * eps,
        ),
        *tracking_checks(outcome, l1_bound=0.02),
        *deviation_checks(
            outcome, {"formation_error": FORM_TOL}, {"formation_error": FORM_DEGRADE}
        ),
    ]


CH8_FORMATION = ScenarioSpec(
    id="ch8-formation",
    title="Formation control with collision avoidance of uncertain agents (chapter-5 framework)",
    chapter="8.2",
    figures=(),
    equations=("8 (formation potential with collision avoidance)", "5 (framework)"),
    reproduces="from the rotated shape the ideal agents reach the polygon formation without "
    "coming closer than r_s while the avoidance term acts; under L1 the uncertain "
    "agents stay within their tracking bound of them, under the nominal baseline the "
    "formation keeps an error",
    params={
        "n_agents": Param(10, "int", "number of agents", our_choice=True),
        "shape_radius": Param(
            5.0, "float", "radius of the desired regular polygon [m]", our_choice=True
        ),
        "k_f": Param(1.0, "float", "formation gain k_f", our_choice=True),
        "k_v": Param(1.0, "float", "velocity-agreement gain k_v", our_choice=True),
        "k_d": Param(1.0, "float", "damping k_d relative to the leader velocity", our_choice=True),
        "k_c": Param(1.0, "float", "collision-avoidance gain k_c", our_choice=True),
        "detection_radius": Param(
            2.5, "float", "R: avoidance starts below this distance [m]", our_choice=True
        ),
        "safety_radius": Param(
            1.0, "float", "r_s: a pair at or below it is a collision [m]", our_choice=True
        ),
        "initial_rotation_deg": Param(
            90.0,
            "float",
            "initial positions: the shape rotated by this angle [deg]",
            our_choice=True,
        ),
        "jitter": Param(
            0.3, "float", "initial positions: + uniform(-jitter, jitter) [m]", our_choice=True
        ),
        "leader_vx": Param(0.5, "float", "leader velocity x [m/s]", our_choice=True),
        "leader_vy": Param(0.0, "float", "leader velocity y [m/s]", our_choice=True),
        **group_params("affine"),
        **tracker_params(t_final=20.0),
    },
    runner=run_formation,
    plotter=plot_framework_outcome,
    outputs=OUTPUTS,
    uncertain=UNCERTAIN_GROUP,
    checks=checks_formation,
    notes=(
        TRACKER_NOTE,
        "Potentials can stop at local minima: convergence is claimed from the stated "
        "initial conditions (the shape rotated by 90 degrees plus jitter), not from any.",
        "The real agents' pairwise distance is at least the ideal one minus the two "
        "agents' tracking errors, so the guaranteed clearance is r_s - 2 max ||q_i - q_i^id||.",
    ),
    quick={"n_agents": 6, "shape_radius": 3.0, "t_final": 15.0, "T_s": 1e-3, "animation_frames": 8},
)
