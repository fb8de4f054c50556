"""Scenarios ``ch7-consensus`` and ``ch7-leader``: chapter 7 on the chapter-5 framework.

Ideal agents run second-order consensus (dissertation ch. 7; Ren & Atkins 2007)
on a connected undirected graph::

    u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j))                      (ch7-consensus)
    u_i = a_0 - sum_j a_ij (...) - b_i ((q_i - q_0) + gamma (p_i - p_0))     (ch7-leader)

and a heterogeneous group of affine uncertain agents (time-varying input gain
with drag and disturbances, and unmeasured internal dynamics; see
:func:`~l1coord.scenarios.framework_params.make_agents`) tracks them under the
L1, nominal and MRAC trackers.  On a connected undirected graph every ideal agent
reaches ``mean q(0) + t mean p(0)`` and ``mean p(0)``; with the leader, every
agent reaches ``(q_0(t), p_0(t))``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..cooperative import Consensus, LeaderConsensus
from ..errors import ValidationError, describe
from ..metrics import consensus_disagreement, leader_tracking_error
from ..plotting.framework import plot_framework_outcome
from .framework_scenarios import (
    METRICS_NOTE,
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
from .network import fixed_graph, graph_params, initial_rng, leader_state, n_agents
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = ["CH7_CONSENSUS", "CH7_LEADER"]

_GRAPH = graph_params(("random", "cycle"), 0.25)

#: Thresholds of the checks [m]: L1 within COORD_TOL of the ideal network's
#: final disagreement; the nominal baseline beyond COORD_DEGRADE (the nominal
#: steady tracking offsets, about (disturbance / |a_m|) / K_q = 0.05 m per agent
#: for the default group, differ between heterogeneous agents).
COORD_TOL = 0.01
COORD_DEGRADE = 0.02


def _initial(values: dict, seed, n: int):
    rng = initial_rng(seed)
    q0 = rng.normal(scale=values["position_spread"], size=(n, 2))
    p0 = rng.normal(scale=values["speed"], size=(n, 2))
    return q0, p0


def run_consensus(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch7-consensus``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    n = n_agents(values, 3)
    g = fixed_graph(values, n)
    q0, p0 = _initial(values, seed, n)
    mq, mp = q0.mean(axis=0), p0.mean(axis=0)

    def series(t, q, v, lq, lp, agents=None):
        target = mq + t[:, None] * mp
        return {
            "position_disagreement": consensus_disagreement(q),
            "velocity_disagreement": consensus_disagreement(v),
            "distance_to_moving_average": leader_tracking_error(q, target, mode="max"),
        }

    setup = NetworkSetup(
        law=Consensus(gamma=values["gamma"]),
        topology=g,
        agents=tuple(make_agents(values, "affine", n, seed)),
        q0=q0,
        p0=p0,
        series=series,
        adjacency=g.adjacency,
        attrs={"law": "second-order consensus", "gamma": values["gamma"]},
    )
    out = run_trackers(spec, seed, values, setup, progress=progress)
    out.extra["log"] = (
        "position_disagreement",
        "velocity_disagreement",
        "distance_to_moving_average",
    )
    out.metrics["initial_position_disagreement"] = float(consensus_disagreement(q0))
    return out


def checks_consensus(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Ideal consensus reached; L1 keeps the real group's disagreement at the ideal's; nominal does
    not."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    ideal = m["coordination"]["ideal"]
    d0 = m["initial_position_disagreement"]
    return [
        check(
            "ideal network: position disagreement below 2 % of its initial value",
            ideal["position_disagreement"],
            ideal["position_disagreement"] < 0.02 * d0,
        ),
        check(
            "ideal network: every agent within 2 % of the initial disagreement of "
            "mean q(0) + t mean p(0)",
            ideal["distance_to_moving_average"],
            ideal["distance_to_moving_average"] < 0.02 * d0,
        ),
        *tracking_checks(outcome, l1_bound=0.02),
        *deviation_checks(
            outcome,
            {"position_disagreement": COORD_TOL, "distance_to_moving_average": 2 * COORD_TOL},
            {"position_disagreement": COORD_DEGRADE},
        ),
    ]


def run_leader(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch7-leader``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    n = n_agents(values, 3)
    g = fixed_graph(values, n)
    q0, p0 = _initial(values, seed, n)
    k = int(values["n_informed"])
    if not 1 <= k <= n:
        raise ValidationError(describe("n_informed", f"between 1 and n_agents = {n}", k))
    b = np.zeros(n)
    b[:k] = values["pinning_gain"]
    leader = leader_state(values)

    def series(t, q, v, lq, lp, agents=None):
        return {
            "leader_tracking_error": leader_tracking_error(q, lq, mode="max"),
            "leader_velocity_error": leader_tracking_error(v, lp, mode="max"),
            "position_disagreement": consensus_disagreement(q),
        }

    setup = NetworkSetup(
        law=LeaderConsensus(gamma=values["gamma"], b=b),
        topology=g,
        agents=tuple(make_agents(values, "affine", n, seed)),
        q0=q0,
        p0=p0,
        leader=leader,
        series=series,
        adjacency=g.adjacency,
        attrs={
            "law": "consensus with a virtual leader",
            "gamma": values["gamma"],
            "informed_agents": list(range(k)),
        },
    )
    out = run_trackers(spec, seed, values, setup, progress=progress)
    out.extra["log"] = ("leader_tracking_error", "leader_velocity_error", "position_disagreement")
    out.metrics["initial_leader_tracking_error"] = float(
        leader_tracking_error(q0, leader[0], mode="max")
    )
    return out


def checks_leader(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Ideal agents reach the leader; L1 keeps the real group there; nominal does not."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    ideal = m["coordination"]["ideal"]
    e0 = m["initial_leader_tracking_error"]
    return [
        check(
            "ideal network: max_i ||q_i - q_0|| below 5 % of its initial value",
            ideal["leader_tracking_error"],
            ideal["leader_tracking_error"] < 0.05 * e0,
        ),
        *tracking_checks(outcome, l1_bound=0.02),
        *deviation_checks(
            outcome,
            {"leader_tracking_error": 2 * COORD_TOL},
            {"leader_tracking_error": COORD_DEGRADE},
        ),
    ]


_COMMON = {
    "n_agents": Param(20, "int", "number of agents", our_choice=True),
    "gamma": Param(1.0, "float", "velocity gain gamma of the consensus law", our_choice=True),
    "position_spread": Param(
        5.0, "float", "initial positions normal(0, spread^2) per axis [m]", our_choice=True
    ),
    "speed": Param(
        1.0, "float", "initial velocities normal(0, speed^2) per axis [m/s]", our_choice=True
    ),
    **_GRAPH,
    **group_params("affine"),
}

_NOTES = (
    TRACKER_NOTE,
    METRICS_NOTE,
)

CH7_CONSENSUS = ScenarioSpec(
    id="ch7-consensus",
    title="Second-order consensus of uncertain agents on the chapter-5 framework",
    chapter="7.2",
    figures=(),
    equations=("7 (normal consensus)", "5 (framework)"),
    reproduces="the ideal agents reach mean q(0) + t mean p(0); under L1 the uncertain agents "
    "stay with them, under the nominal baseline each keeps a steady offset",
    params={**_COMMON, **tracker_params(t_final=15.0)},
    runner=run_consensus,
    plotter=plot_framework_outcome,
    outputs=OUTPUTS,
    uncertain=UNCERTAIN_GROUP,
    checks=checks_consensus,
    notes=_NOTES,
    quick={
        "n_agents": 8,
        "t_final": 12.0,
        "T_s": 1e-3,
        "animation_frames": 8,
        "edge_probability": 0.4,
    },
)

CH7_LEADER = ScenarioSpec(
    id="ch7-leader",
    title="Consensus with a virtual leader, some agents informed, on the chapter-5 framework",
    chapter="7.3",
    figures=(),
    equations=("7 (consensus with a virtual leader)", "5 (framework)"),
    reproduces="the ideal agents reach the virtual leader's position and velocity although "
    "only n_informed of them know it; L1 keeps the uncertain agents there",
    params={
        **_COMMON,
        "n_informed": Param(
            3, "int", "agents 0..n_informed-1 know the leader (b_i > 0)", our_choice=True
        ),
        "pinning_gain": Param(1.0, "float", "b_i of the informed agents", our_choice=True),
        "leader_x": Param(0.0, "float", "leader initial position x [m]", our_choice=True),
        "leader_y": Param(0.0, "float", "leader initial position y [m]", our_choice=True),
        "leader_vx": Param(1.0, "float", "leader velocity x [m/s]", our_choice=True),
        "leader_vy": Param(0.5, "float", "leader velocity y [m/s]", our_choice=True),
        **tracker_params(t_final=20.0),
    },
    runner=run_leader,
    plotter=plot_framework_outcome,
    outputs=OUTPUTS,
    uncertain=UNCERTAIN_GROUP,
    checks=checks_leader,
    notes=_NOTES,
    quick={
        "n_agents": 8,
        "t_final": 20.0,
        "T_s": 1e-3,
        "animation_frames": 8,
        "edge_probability": 0.4,
        "n_informed": 2,
    },
)
