"""Scenarios ``ch6-flocking-fixed``, ``ch6-flocking-switching``, ``ch6-flocking-large`` and
``ch6-flocking-huge``: chapter 6 on the chapter-5 framework.

Ideal agents flock with Olfati-Saber's (2006) potentials (standard parameters
``eps = 0.1, a = b = 5, h = 0.2, d = 7, r = 1.2 d``):

* ``ch6-flocking-fixed`` -- fixed neighbour sets: the disk graph of radius ``r``
  of the initial positions (connected, checked), kept for the whole run, with
  the pair potential *without* the ``rho_h`` cutoff on its edges
  (:class:`~l1coord.cooperative.FixedGraphFlocking`), so an edge keeps its force
  when a pair drifts past ``r``;
* ``ch6-flocking-switching`` -- neighbours within ``r`` recomputed as the ideal
  agents move, Algorithm 2 with a virtual leader (gamma-agent)
  (:class:`~l1coord.cooperative.FlockingAlgorithm2`);
* ``ch6-flocking-large`` and ``ch6-flocking-huge`` -- the switching scenario with
  1,000 and 10,000 uncertain agents under L1 and the nominal baseline, the ideal
  network multirate (``ideal_every``) and the per-agent work on all cores.

The fixed scenario runs a group with non-affine chapter-2 agents (MRAC is not
defined for them and is skipped); the switching scenario an affine group under
L1, nominal and MRAC.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..cooperative import FixedGraphFlocking, FlockingAlgorithm2
from ..errors import ValidationError, describe
from ..graphs import FixedTopology, ProximityTopology
from ..metrics import (
    cohesion_radius,
    deviation_energy,
    leader_tracking_error,
    min_distance,
    relative_connectivity,
    velocity_mismatch,
)
from ..plotting.framework import plot_framework_outcome
from ..potentials import FlockingParams
from .framework_params import scale_params
from .framework_scenarios import (
    METRICS_NOTE,
    OUTPUTS,
    TRACKER_NOTE,
    UNCERTAIN_GROUP,
    NetworkSetup,
    check,
    deviation_checks,
    edge_deviation_energy,
    failed_checks,
    group_params,
    make_agents,
    run_trackers,
    tracker_params,
    tracking_checks,
)
from .network import grid_positions, initial_rng, leader_state, n_agents
from .spec import Param, ScenarioOutcome, ScenarioSpec

__all__ = ["CH6_FIXED", "CH6_SWITCHING", "CH6_LARGE", "CH6_HUGE"]


def _initial(values: dict, seed):
    n = n_agents(values, 2)
    rng = initial_rng(seed)
    q0 = grid_positions(n, values["spacing"], values["jitter"], rng)
    p0 = rng.uniform(-values["speed"], values["speed"], q0.shape)
    return n, q0, p0


def _disk_graph(q0: np.ndarray, r: float) -> FixedTopology:
    dist = np.linalg.norm(q0[:, None] - q0[None], axis=-1)
    A = ((dist < r) & ~np.eye(q0.shape[0], dtype=bool)).astype(float)
    g = FixedTopology(A)
    if not g.is_connected():
        raise ValidationError(
            describe(
                "spacing",
                f"initial positions whose disk graph of radius r = {r:g} is connected",
                "a disconnected graph",
                hint="reduce spacing or jitter",
            )
        )
    return g


# ---------------------------------------------------------------------------- fixed
def _max_edge_error(q: np.ndarray, edges: np.ndarray, d: float) -> np.ndarray:
    """``max_({i,j} in E) | ||q_j - q_i|| - d |`` over the fixed edges, shape (T,)."""
    dist = np.linalg.norm(q[:, edges[:, 1]] - q[:, edges[:, 0]], axis=-1)
    if dist.shape[1] == 0:
        return np.full(dist.shape[0], np.nan)
    return np.abs(dist - d).max(axis=1)


def run_fixed(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch6-flocking-fixed``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    n, q0, p0 = _initial(values, seed)
    prm = FlockingParams()
    g = _disk_graph(q0, prm.r)
    edges = g.edges()

    def series(t, q, v, lq, lp, agents=None):
        e = edges
        if agents is not None:  # the edges between the given agents, renumbered
            index = np.full(n, -1)
            index[agents] = np.arange(len(agents))
            e = index[edges]
            e = e[(e >= 0).all(axis=1)]
        return {
            "velocity_mismatch": velocity_mismatch(v),
            "deviation_energy": edge_deviation_energy(q, e, prm.d),
            "max_edge_length_error": _max_edge_error(q, e, prm.d),
            "relative_connectivity": relative_connectivity(q, r=prm.r),
            "cohesion_radius": cohesion_radius(q),
            "min_distance": min_distance(q),
        }

    setup = NetworkSetup(
        law=FixedGraphFlocking(prm),
        topology=g,
        agents=tuple(make_agents(values, "nonaffine", n, seed)),
        q0=q0,
        p0=p0,
        series=series,
        adjacency=g.adjacency,
        attrs={
            "law": "fixed-graph flocking (no cutoff on fixed edges)",
            "d": prm.d,
            "r": prm.r,
            "n_edges": int(edges.shape[0]),
        },
    )
    out = run_trackers(spec, seed, values, setup, progress=progress)
    out.extra["log"] = ("velocity_mismatch", "deviation_energy", "max_edge_length_error")
    out.metrics["initial_velocity_mismatch"] = float(velocity_mismatch(p0))
    return out


#: Thresholds of the flocking checks (absolute deviations of final values from
#: the ideal network's).  The position loop ``y* = p_id + K_q (q_id - q)`` turns a
#: steady velocity disturbance into a steady *position* offset of about
#: (disturbance / |a_m|) / K_q = 0.05 m per agent under the nominal baseline,
#: with the velocities matched again; so the nominal baseline shows in the
#: first-order position metrics (minimum distance, cohesion radius, the largest
#: edge-length error on a fixed graph: all 2-Lipschitz in the positions) and
#: hardly in the velocity mismatch, and near a lattice the deviation energy is
#: quadratic in the offsets, so it is only bounded for L1.  Velocity mismatch
#: [m^2/s^2]: L1 within FLOCK_K_TOL.  Positions [m]: L1 within FLOCK_Q_TOL,
#: nominal beyond FLOCK_Q_DEGRADE (FLOCK_EDGE_DEGRADE for the largest edge
#: error, one pair's difference of offsets).  Deviation energy [m^2]: L1 within
#: FLOCK_E_TOL.
FLOCK_K_TOL = 1e-3
FLOCK_Q_TOL = 0.01
FLOCK_Q_DEGRADE = 0.02
FLOCK_EDGE_DEGRADE = 0.015
FLOCK_E_TOL = 0.002


def checks_fixed(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Ideal velocity agreement on the fixed graph; L1 keeps the real flock at the ideal's."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    ideal = m["coordination"]["ideal"]
    k0 = m["initial_velocity_mismatch"]
    return [
        check(
            "ideal network: velocity mismatch below 1 % of its initial value",
            ideal["velocity_mismatch"],
            ideal["velocity_mismatch"] < 0.01 * k0,
        ),
        *tracking_checks(outcome, l1_bound=0.05),
        *deviation_checks(
            outcome,
            {
                "velocity_mismatch": FLOCK_K_TOL,
                "deviation_energy": FLOCK_E_TOL,
                "max_edge_length_error": FLOCK_Q_TOL,
            },
            {"max_edge_length_error": FLOCK_EDGE_DEGRADE},
        ),
    ]


# ------------------------------------------------------------------------ switching
def run_switching(
    spec: ScenarioSpec, seed: int | None, *, progress: Callable[[int, int], None] | None = None
) -> ScenarioOutcome:
    """Run ``ch6-flocking-switching``: a pure function of ``(spec, seed)``."""
    values = spec.sampled_values(seed)
    n, q0, p0 = _initial(values, seed)
    prm = FlockingParams(c1=values["c1"])
    leader = leader_state(values)

    def series(t, q, v, lq, lp, agents=None):
        return {
            "velocity_mismatch": velocity_mismatch(v),
            "deviation_energy": deviation_energy(q, prm.d, prm.r),
            "relative_connectivity": relative_connectivity(q, r=prm.r),
            "cohesion_radius": cohesion_radius(q),
            "min_distance": min_distance(q),
            "leader_tracking_error": leader_tracking_error(q, lq, mode="centroid"),
        }

    setup = NetworkSetup(
        law=FlockingAlgorithm2(prm),
        topology=ProximityTopology(prm.r, skin=values["neighbour_skin"] * prm.r),
        agents=tuple(make_agents(values, "affine", n, seed)),
        q0=q0,
        p0=p0,
        leader=leader,
        series=series,
        radius=prm.r,
        attrs={
            "law": "Olfati-Saber Algorithm 2 (proximity graph)",
            "d": prm.d,
            "r": prm.r,
            "c1": prm.c1,
            "c2": prm.c2,
        },
    )
    out = run_trackers(spec, seed, values, setup, progress=progress)
    out.extra["log"] = ("velocity_mismatch", "deviation_energy", "leader_tracking_error")
    out.metrics["initial_velocity_mismatch"] = float(velocity_mismatch(p0))
    return out


def checks_switching(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """Ideal flock forms and follows the leader; L1 keeps the real flock at the ideal's."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    m = outcome.metrics
    ideal = m["coordination"]["ideal"]
    k0 = m["initial_velocity_mismatch"]
    d = FlockingParams().d
    l1 = m["coordination"]["l1"]
    return [
        check(
            "ideal network: velocity mismatch below 1 % of its initial value",
            ideal["velocity_mismatch"],
            ideal["velocity_mismatch"] < 0.01 * k0,
        ),
        check(
            "ideal network: minimum distance over the run above d/4",
            ideal["min_distance_over_run"],
            ideal["min_distance_over_run"] > 0.25 * d,
        ),
        check(
            "L1: real proximity graph as connected as the ideal one at the end",
            l1["relative_connectivity"],
            l1["relative_connectivity"] >= ideal["relative_connectivity"],
        ),
        *tracking_checks(outcome, l1_bound=0.05),
        *deviation_checks(
            outcome,
            {
                "velocity_mismatch": FLOCK_K_TOL,
                "min_distance": FLOCK_Q_TOL,
                "cohesion_radius": FLOCK_Q_TOL,
            },
            {"min_distance": FLOCK_Q_DEGRADE},
        ),
    ]


_FLOCK = {
    "n_agents": Param(20, "int", "number of agents", our_choice=True),
    "spacing": Param(5.0, "float", "initial grid spacing [m]", our_choice=True),
    "jitter": Param(
        1.0, "float", "initial positions: grid + uniform(-jitter, jitter) [m]", our_choice=True
    ),
    "speed": Param(
        1.0, "float", "initial velocities uniform(-speed, speed) per axis [m/s]", our_choice=True
    ),
}

_NOTES = (
    TRACKER_NOTE,
    "Olfati-Saber (2006) standard parameters eps = 0.1, a = b = 5, h_alpha = 0.2, d = 7, "
    "r = 1.2 d; sigma-norm images d_alpha = ||d||_sigma, r_alpha = ||r||_sigma.",
    METRICS_NOTE,
)

CH6_FIXED = ScenarioSpec(
    id="ch6-flocking-fixed",
    title="Flocking of uncertain non-affine agents under a fixed graph (chapter-5 framework)",
    chapter="6.2",
    figures=(),
    equations=(
        "6 (flocking under a fixed graph)",
        "Olfati-Saber (2006) eqs. (8), (10), (23)",
        "5 (framework)",
    ),
    reproduces="on fixed neighbour sets the ideal agents align their velocities; under L1 the "
    "uncertain non-affine agents fly with them, under the nominal baseline they keep "
    "velocity errors (MRAC is not defined for non-affine agents)",
    params={
        **_FLOCK,
        "spacing": Param(
            7.0,
            "float",
            "initial grid spacing [m] (= d: the grid edges are "
            "the fixed neighbour sets, diagonals 9.9 > r stay out)",
            our_choice=True,
        ),
        "jitter": Param(
            0.5, "float", "initial positions: grid + uniform(-jitter, jitter) [m]", our_choice=True
        ),
        **group_params("nonaffine"),
        **tracker_params(t_final=20.0),
    },
    runner=run_fixed,
    plotter=plot_framework_outcome,
    outputs=OUTPUTS,
    uncertain=UNCERTAIN_GROUP,
    checks=checks_fixed,
    notes=_NOTES
    + (
        "Fixed neighbour sets: the disk graph of radius r of the initial "
        "positions (our choice), kept for the whole run; edge potential without "
        "the rho_h cutoff of Olfati-Saber (2006), which would drop a pair that "
        "drifts past r (our choice). Deviation energy is taken over the fixed "
        "edges.",
        "MRAC is skipped: NonAffineAgent is not affine in u.",
    ),
    quick={"n_agents": 8, "t_final": 10.0, "T_s": 1e-3, "animation_frames": 8},
)

CH6_SWITCHING = ScenarioSpec(
    id="ch6-flocking-switching",
    title="Flocking of uncertain agents under a time-varying proximity graph with a virtual "
    "leader (chapter-5 framework)",
    chapter="6.3",
    figures=(),
    equations=(
        "6 (flocking under a time-varying graph)",
        "Olfati-Saber (2006) eqs. (8), (10), (24)",
        "5 (framework)",
    ),
    reproduces="with neighbours recomputed as agents move, the ideal agents form a flock that "
    "follows the virtual leader; L1 keeps the uncertain agents with their ideal "
    "agents, the nominal baseline and MRAC are compared",
    params={
        **_FLOCK,
        "c1": Param(0.1, "float", "navigational gain c1 (c2 = 2 sqrt(c1))", our_choice=True),
        "leader_x": Param(0.0, "float", "leader initial position x [m]", our_choice=True),
        "leader_y": Param(0.0, "float", "leader initial position y [m]", our_choice=True),
        "leader_vx": Param(1.0, "float", "leader velocity x [m/s]", our_choice=True),
        "leader_vy": Param(0.0, "float", "leader velocity y [m/s]", our_choice=True),
        "neighbour_skin": Param(
            0.1,
            "float",
            "Verlet skin of the neighbour search, times r (0: the graph searched from scratch "
            "at every evaluation; the graph, and so the run, is the same either way)",
            our_choice=True,
        ),
        **group_params("affine"),
        **tracker_params(t_final=30.0),
    },
    runner=run_switching,
    plotter=plot_framework_outcome,
    outputs=OUTPUTS,
    uncertain=UNCERTAIN_GROUP,
    checks=checks_switching,
    notes=_NOTES + ("c1 = 0.1 (our choice; see FlockingParams on why c1 is kept weak).",),
    quick={"n_agents": 10, "t_final": 15.0, "T_s": 1e-3, "animation_frames": 8},
)


# ------------------------------------------------------------------- large swarms
def checks_large(outcome: ScenarioOutcome) -> list[tuple[str, str, bool]]:
    """The switching scenario's checks that hold at any group size: no ideal collision,
    L1 within its tracking bound of the ideal network, the nominal baseline worse."""
    bad = failed_checks(outcome)
    if bad:
        return bad
    ideal = outcome.metrics["coordination"]["ideal"]
    dev = outcome.metrics["coordination_deviation_from_ideal"]
    d = FlockingParams().d
    return [
        check(
            "ideal network: minimum distance over the run above d/4",
            ideal["min_distance_over_run"],
            ideal["min_distance_over_run"] > 0.25 * d,
        ),
        *tracking_checks(outcome, l1_bound=0.05),
        *deviation_checks(
            outcome, {"min_distance": FLOCK_Q_TOL, "cohesion_radius": FLOCK_Q_TOL}, {}
        ),
        check(
            "nominal: final min_distance further from the ideal network's than under L1",
            dev["nominal"]["min_distance"],
            dev["nominal"]["min_distance"] > dev["l1"]["min_distance"],
        ),
    ]


_MULTIRATE_NOTE = (
    "Multirate (our choice, ideal_every = 10): the ideal network takes RK4 steps of "
    "H = 10 h = 1e-3 s, so its states at multiples of H are the ideal-only run's with step "
    "H; between them the trackers read q_id, p_id by cubic Hermite interpolation (error "
    "O(H^4)) and u^c by linear interpolation (O(H^2)). Measured on ch6-flocking-switching "
    "(50 agents, 30 s, benchmarks/framework_speed.py): ideal_every = 10 moves the real "
    "positions by at most 3.7e-7 m, against an L1 tracking error of 0.021 m."
)

_SCALE_NOTE = (
    "c1 = 0.001 (our choice): with the c1 = 0.1 of ch6-flocking-switching the pull "
    "-c1 (q_i - q_r), which grows with the distance to the leader, drives the ideal agents "
    "of a 1,000-agent flock into each other within 10 s (minimum distance 0). "
    "Checks: those of ch6-flocking-switching that do not depend on the flock having formed "
    "within the horizon (no ideal collision; L1 within its tracking bound of the ideal "
    "network and its minimum distance and cohesion radius within 0.01 m of the ideal "
    "network's; the nominal baseline worse in tracking error and minimum distance); MRAC "
    "is not run (trackers = l1+nominal) to keep the run within minutes. Figures: trails of "
    "an evenly spaced subset of the agents over "
    "the density of the final positions; error and control bands (median, 5-95 % band, "
    "maximum over the agents); the animation draws the agents as small dots without edges."
)


def _large_spec(sid: str, n: int, t_final: float, record_dt: float, quick: dict) -> ScenarioSpec:
    params = dict(CH6_SWITCHING.params)
    params["n_agents"] = Param(n, "int", "number of agents", our_choice=True)
    params["spacing"] = Param(
        7.0,
        "float",
        "initial grid spacing [m] (= d: a lattice near the flock's equilibrium; a denser "
        "start makes a large flock burst apart)",
        our_choice=True,
    )
    params["jitter"] = Param(
        0.5, "float", "initial positions: grid + uniform(-jitter, jitter) [m]", our_choice=True
    )
    params.update(tracker_params(t_final=t_final, frames=40))
    params["record_dt"] = Param(
        record_dt, "float", "recording interval [s] (a multiple of h)", our_choice=True
    )
    params["c1"] = Param(
        0.001,
        "float",
        "navigational gain c1 (c2 = 2 sqrt(c1)); weak: a strong pull of every agent to the "
        "leader crushes a large flock",
        our_choice=True,
    )
    params.update(scale_params(ideal_every=10, trackers="l1+nominal"))
    return ScenarioSpec(
        id=sid,
        title=f"Flocking of {n:,} uncertain agents under a time-varying proximity graph "
        "with a virtual leader (chapter-5 framework)",
        chapter="6.3",
        figures=(),
        equations=CH6_SWITCHING.equations,
        reproduces=f"the switching-graph flock at {n:,} agents: L1 keeps every uncertain "
        "agent within its tracking bound of its ideal agent, the nominal baseline does not",
        params=params,
        runner=run_switching,
        plotter=plot_framework_outcome,
        outputs=OUTPUTS,
        uncertain=UNCERTAIN_GROUP,
        checks=checks_large,
        notes=_NOTES + (_MULTIRATE_NOTE, _SCALE_NOTE),
        quick=quick,
    )


CH6_LARGE = _large_spec(
    "ch6-flocking-large",
    1_000,
    10.0,
    0.05,
    # the quick variant keeps the 1,000 agents over a shorter horizon, on the serial loop
    # (the compiled loop of ch6-flocking-switching; the same results as the parallel one)
    {"t_final": 1.0, "T_s": 1e-3, "record_dt": 0.05, "animation_frames": 8, "parallel": "off"},
)

CH6_HUGE = _large_spec(
    "ch6-flocking-huge",
    10_000,
    10.0,
    0.2,
    # the quick variant is the large one's code path on 400 agents (more than the figures
    # draw one by one)
    {
        "n_agents": 400,
        "t_final": 1.0,
        "T_s": 1e-3,
        "record_dt": 0.1,
        "animation_frames": 4,
        "parallel": "off",
    },
)
