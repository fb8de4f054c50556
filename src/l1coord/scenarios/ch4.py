"""Scenario ``ch4-two-agent``: chapter 4's two-agent cooperative system on the chapter-5 framework.

Two chapter-2-class agents with different nonlinearities -- agent 1 the
non-affine form ``v' = -a tanh(v/2) + (b + cos(v u)) u + c + e sin(q) + g tanh(z)``
with internal dynamics, agent 2 an input gain modulated by unmeasured internal
states (:mod:`l1coord.models.agents`).  Objective (our choice; a reconstruction of
chapter 4's two-agent system): agent 1 tracks the reference ``r(t) = r_0 + v_r t``,
agent 2 keeps ``y_2 = y_1 + delta``; each follows its ideal agent through its own tracker, and
the agents exchange only desired (ideal) outputs: agent 2's ideal agent listens
to agent 1's ideal agent.

Ideal law (our choice): leader-following consensus
(:class:`~l1coord.cooperative.LeaderConsensus`) with the reference as the
virtual leader known to agent 1 only (``b = (b_1, 0)``) and the directed edge
``2 <- 1``, run in *slot coordinates* ``xi_i = y_i - c_i`` with the slot offsets
``c_1 = 0``, ``c_2 = delta``::

    u_1 = -b_1 ((xi_1 - r) + gamma (p_1 - r'))
    u_2 = -((xi_2 - xi_1) + gamma (p_2 - p_1))

so ``xi_1 -> r`` and ``xi_2 -> xi_1``, i.e. ``y_1 -> r`` and ``y_2 - y_1 -> delta``.
The framework runs in slot coordinates; the dataset gives physical positions
``y_i = xi_i + c_i`` (real and ideal alike; the tracking error is the same in
both frames).  The agents' position-dependent uncertain terms (``sin(q)``) are
evaluated on the slot coordinate: since their coefficients are unknown to every
tracker, this is another member of the same uncertain class.

MRAC is skipped: agent 1 is not affine in ``u``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..cooperative import LeaderConsensus
from ..graphs import FixedTopology
from ..metrics import leader_tracking_error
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
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = ["CH4_TWO_AGENT"]

#: Thresholds [m]: under L1 the final offset and reference errors within
#: TWO_TOL of the ideal pair's; the nominal baseline beyond TWO_DEGRADE
#: (its steady offsets of about (disturbance / |a_m|) / K_q = 0.05 m).
TWO_TOL = 0.01
TWO_DEGRADE = 0.02


def run_two_agent(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch4-two-agent``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    delta = np.array([values["delta_x"], values["delta_y"]])
    offsets = np.array([[0.0, 0.0], delta])
    y0 = np.array(
        [[values["agent1_x"], values["agent1_y"]], [values["agent2_x"], values["agent2_y"]]]
    )
    leader = np.array(
        [[values["r0_x"], values["r0_y"]], [values["vr_x"], values["vr_y"]], [0.0, 0.0]]
    )
    graph = FixedTopology(np.array([[0.0, 0.0], [1.0, 0.0]]))  # agent 2 listens to agent 1
    law = LeaderConsensus(gamma=values["gamma"], b=np.array([values["b1"], 0.0]))

    def series(t, q, v, lq, lp):
        return {
            "leader_tracking_error": np.linalg.norm(q[:, 0] - lq, axis=-1),
            "offset_error": np.linalg.norm(q[:, 1] - q[:, 0] - delta, axis=-1),
            "velocity_error_to_leader": leader_tracking_error(v, lp, mode="max"),
        }

    setup = NetworkSetup(
        law=law,
        topology=graph,
        agents=tuple(make_agents(values, "nonaffine", 2, seed)),
        q0=y0 - offsets,
        p0=np.zeros((2, 2)),
        leader=leader,
        series=series,
        offsets=offsets,
        adjacency=graph.adjacency,
        attrs={
            "law": "leader-following consensus in slot coordinates",
            "delta": delta.tolist(),
            "position_frame": "physical y_i = slot coordinate + c_i, c = (0, delta)",
        },
    )
    out = run_trackers(spec, seed, values, setup, progress=progress)
    out.extra["log"] = ("leader_tracking_error", "offset_error", "velocity_error_to_leader")
    return out


def checks_two_agent(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Ideal pair meets the objective; L1 keeps the real pair there; nominal does not."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    ideal = outcome.metrics["coordination"]["ideal"]
    return [
        check(
            "ideal pair: ||y_1 - r|| below 1 % of its maximum over the run, at the end",
            ideal["leader_tracking_error"],
            ideal["leader_tracking_error"] < 0.01 * ideal["leader_tracking_error_max"],
        ),
        check(
            "ideal pair: ||y_2 - y_1 - delta|| below 1 % of its maximum over the run, at the end",
            ideal["offset_error"],
            ideal["offset_error"] < 0.01 * ideal["offset_error_max"],
        ),
        *tracking_checks(outcome, l1_bound=0.02),
        *deviation_checks(
            outcome,
            {"leader_tracking_error": TWO_TOL, "offset_error": TWO_TOL},
            {"offset_error": TWO_DEGRADE},
        ),
    ]


_GROUP = group_params("nonaffine")
del _GROUP["agent_seed"]

CH4_TWO_AGENT = ScenarioSpec(
    id="ch4-two-agent",
    title="Cooperative adaptive control of a two-agent system (chapter-5 framework)",
    chapter="4.4",
    figures=(),
    equations=(
        "4.3 (cooperative adaptive control law, our reading)",
        "2.3.1-2.3.4",
        "5 (framework)",
    ),
    reproduces="agent 1 tracks r(t) and agent 2 keeps y_2 = y_1 + delta, exchanging only "
    "ideal outputs; under L1 both real agents stay on their ideal agents, under the "
    "nominal baseline they keep steady errors",
    params={
        "delta_x": Param(
            -3.0, "float", "desired offset delta of agent 2 from agent 1, x [m]", our_choice=True
        ),
        "delta_y": Param(2.0, "float", "desired offset delta, y [m]", our_choice=True),
        "agent1_x": Param(2.0, "float", "agent 1 initial position x [m]", our_choice=True),
        "agent1_y": Param(-2.0, "float", "agent 1 initial position y [m]", our_choice=True),
        "agent2_x": Param(-1.0, "float", "agent 2 initial position x [m]", our_choice=True),
        "agent2_y": Param(-3.0, "float", "agent 2 initial position y [m]", our_choice=True),
        "r0_x": Param(0.0, "float", "reference r(0), x [m]", our_choice=True),
        "r0_y": Param(0.0, "float", "reference r(0), y [m]", our_choice=True),
        "vr_x": Param(1.0, "float", "reference velocity r', x [m/s]", our_choice=True),
        "vr_y": Param(0.5, "float", "reference velocity r', y [m/s]", our_choice=True),
        "gamma": Param(1.5, "float", "velocity gain gamma of the ideal law", our_choice=True),
        "b1": Param(1.0, "float", "agent 1's gain on the reference", our_choice=True),
        "agent_seed": Param(
            5, "int", "seed of the heterogeneous agent draw for seed=None", our_choice=True
        ),
        **_GROUP,
        **tracker_params(t_final=20.0),
    },
    runner=run_two_agent,
    plotter=plot_framework_outcome,
    outputs=OUTPUTS,
    uncertain=UNCERTAIN_GROUP,
    checks=checks_two_agent,
    notes=(
        TRACKER_NOTE,
        "Objective and ideal law are our choice (a reconstruction of chapter 4): "
        "leader-following consensus in slot coordinates xi_i = y_i - c_i, c = (0, delta).",
        "MRAC is skipped: agent 1 (NonAffineAgent) is not affine in u.",
    ),
    quick={"t_final": 12.0, "T_s": 1e-3, "animation_frames": 8},
)
