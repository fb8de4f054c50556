"""Ideal-network consensus scenarios: ``consensus-ideal`` and ``leader-ideal``.

Second-order consensus and consensus with a virtual leader known to some agents, on ideal
agents (dissertation ch. 7); see :mod:`l1coord.scenarios.ideal`.
"""

from __future__ import annotations

import numpy as np

from ..cooperative import (
    Consensus,
    LeaderConsensus,
)
from ..errors import ValidationError, describe
from ..metrics.coordination import (
    consensus_disagreement,
    leader_tracking_error,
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
from .network import fixed_graph, initial_rng, leader_state, n_agents
from .spec import Param, ScenarioOutcome, ScenarioSpec, UncertainParameter

__all__ = ["CONSENSUS_IDEAL", "LEADER_IDEAL"]


def run_consensus_ideal(spec: ScenarioSpec, seed: int | None) -> ScenarioOutcome:
    """Run ``consensus-ideal``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    rng = initial_rng(seed)
    n = n_agents(values, 2)
    g = fixed_graph(values, n)
    q0 = rng.normal(scale=values["spread"], size=(n, 2))
    p0 = rng.normal(scale=values["speed"], size=(n, 2))
    law = Consensus(gamma=values["gamma"])
    run, timing = simulate_network(law, q0, p0, g, values, None)
    target_q = q0.mean(axis=0) + run.time[:, None] * p0.mean(axis=0)
    series = {
        "position_disagreement": consensus_disagreement(run.q),
        "velocity_disagreement": consensus_disagreement(run.p),
        "distance_to_moving_average": leader_tracking_error(run.q, target_q, mode="max"),
        "average_drift": np.linalg.norm(run.q.mean(axis=1) - target_q, axis=1),
    }
    finals = final_values(series)
    finals["average_drift_over_run"] = float(series["average_drift"].max())
    finals["position_scale"] = float(np.abs(q0).max() + run.time[-1] * np.abs(p0).max())
    lam = np.linalg.eigvalsh(g.laplacian())
    finals["slowest_modal_rate"] = float(law.modal_rates(lam).min())
    return build_outcome(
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
    bad = failed_checks(outcome)
    if bad:
        return bad
    f, i = outcome.metrics["final"], outcome.metrics["initial"]
    return [
        check(
            "position disagreement fell by a factor 1e4",
            f["position_disagreement"] / i["position_disagreement"],
            f["position_disagreement"] < 1e-4 * i["position_disagreement"],
        ),
        check(
            "velocity disagreement fell by a factor 1e4",
            f["velocity_disagreement"] / i["velocity_disagreement"],
            f["velocity_disagreement"] < 1e-4 * i["velocity_disagreement"],
        ),
        check(
            "every agent within 1e-3 of mean q(0) + t mean p(0) at the end",
            f["distance_to_moving_average"],
            f["distance_to_moving_average"] < 1e-3,
        ),
        check(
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
        **GRAPH_PARAMS,
        "gamma": Param(1.5, "float", "velocity gain gamma", our_choice=True),
        "spread": Param(5.0, "float", "initial positions N(0, spread^2) per axis", our_choice=True),
        "speed": Param(1.0, "float", "initial velocities N(0, speed^2) per axis", our_choice=True),
        **run_params(80.0, 0.01, 20),
    },
    runner=run_consensus_ideal,
    plotter=plot_outcome,
    outputs=OUTPUTS,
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
    n = n_agents(values, 2)
    g = fixed_graph(values, n)
    k = values["informed"]
    if not 1 <= k <= n:
        raise ValidationError(describe("informed", f"1 to n_agents = {n} informed agents", k))
    b = np.zeros(n)
    b[np.linspace(0, n - 1, k).round().astype(int)] = values["pinning_gain"]
    q0 = rng.normal(scale=values["spread"], size=(n, 2))
    p0 = rng.normal(scale=values["speed"], size=(n, 2))
    law = LeaderConsensus(gamma=values["gamma"], b=b)
    run, timing = simulate_network(law, q0, p0, g, values, leader_state(values))
    series = {
        "leader_position_error": leader_tracking_error(run.q, run.leader[:, :2], mode="max"),
        "leader_velocity_error": leader_tracking_error(run.p, run.leader[:, 2:4], mode="max"),
        "position_disagreement": consensus_disagreement(run.q),
    }
    finals = final_values(series)
    mu = np.linalg.eigvalsh(g.laplacian() + np.diag(b))
    finals["slowest_rate"] = float(min(-np.roots([1.0, law.gamma * m, m]).real.max() for m in mu))
    return build_outcome(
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
    bad = failed_checks(outcome)
    if bad:
        return bad
    f, i = outcome.metrics["final"], outcome.metrics["initial"]
    return [
        check(
            "max ||q_i - q_0|| fell by a factor 1e4",
            f["leader_position_error"] / i["leader_position_error"],
            f["leader_position_error"] < 1e-4 * i["leader_position_error"],
        ),
        check(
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
        **GRAPH_PARAMS,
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
        **run_params(100.0, 0.01, 20),
    },
    runner=run_leader_ideal,
    plotter=plot_outcome,
    outputs=OUTPUTS,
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
