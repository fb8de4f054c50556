"""The chapter-5 framework: zero uncertainty, ideal independence, tracking trends, failures."""

import sys

import numpy as np
import pytest
from _linear_agents import ALPHA, BETA, linear_agent, scenario_agents

from l1coord.cooperative import Consensus, FlockingAlgorithm2, simulate_ideal
from l1coord.cooperative.ideal import network_kernels, network_module
from l1coord.errors import (
    CompilationError,
    ParameterTypeError,
    ShapeError,
    SimulationError,
    ValidationError,
)
from l1coord.framework import (
    Framework,
    L1Tracker,
    MRACTracker,
    NominalTracker,
    simulate_framework,
)
from l1coord.framework.core import _loop
from l1coord.graphs import ProximityTopology, SwitchingTopology, cycle, path
from l1coord.models.agents import (
    InternalDynamicsAgent,
    NonAffineAgent,
    UserAgent,
    VaryingGainAgent,
    heterogeneous,
)

A_M, B_GAIN = ALPHA, BETA


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 2)) * 3.0, rng.normal(size=(n, 2))


def test_zero_uncertainty_real_equals_ideal():
    n = 6
    q0, p0 = _states(n)
    # velocity dynamics equal to the predictor's model, v' = A_m v + B_m u
    agent = UserAgent(f=linear_agent, dim=2, nominal=(A_M * np.eye(2), B_GAIN * np.eye(2)))
    fw = Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=[agent] * n,
        tracker=L1Tracker(a_m=A_M, k=100.0, T_s=1e-4),
        q0=q0,
        p0=p0,
    )
    res = simulate_framework(fw, t_final=3.0, h=1e-4, record_every=10)
    err = np.max(np.abs(res.q - res.q_ideal))
    verr = np.max(np.abs(res.v - res.p_ideal))
    scale = np.max(np.abs(res.q_ideal))
    print("zero uncertainty: max |q - q_id| =", err, "max |v - p_id| =", verr)
    # to integration tolerance: the reference and control are held over a step h = 1e-4
    assert err < 1e-4 * scale and verr < 1e-3
    assert np.max(np.abs(res.signals["sigma_hat"])) < 1e-2


@pytest.mark.parametrize("topology_kind", ["fixed", "switching", "proximity"])
def test_ideal_network_is_independent_of_the_real_agents(topology_kind):
    n = 8
    q0, p0 = _states(n, seed=3)
    if topology_kind == "proximity":
        law = FlockingAlgorithm2()
        rng = np.random.default_rng(4)
        q0 = rng.uniform(-12, 12, size=(n, 2))
        top = ProximityTopology(radius=law.proximity_radius)
    else:
        law = Consensus(gamma=1.5)
        top = (
            cycle(n)
            if topology_kind == "fixed"
            else SwitchingTopology(times=[0.0, 0.5, 1.2], graphs=[cycle(n), path(n), cycle(n)])
        )
    agents = scenario_agents(n)
    ideal = simulate_ideal(law, q0, p0, topology=top, t_final=2.0, h=1e-3, record_every=10)
    runs = []
    # two designs of one tracker: different real agents from one compiled loop
    for tracker in (L1Tracker(T_s=1e-3), L1Tracker(a_m=-4.0, k=20.0, T_s=2e-3)):
        fw = Framework(law=law, topology=top, agents=agents, tracker=tracker, q0=q0, p0=p0)
        runs.append(simulate_framework(fw, t_final=2.0, h=1e-3, record_every=10))
    for res in runs:
        np.testing.assert_array_equal(res.q_ideal, ideal.q)
        np.testing.assert_array_equal(res.p_ideal, ideal.p)
    # the real agents differ between trackers; the ideal network does not notice
    assert np.abs(runs[0].q - runs[1].q).max() > 1e-6
    # the trackers' loops call the ideal-only run's compiled network, not copies of it
    shared = network_module(network_kernels(law, n_agents=len(agents))).ideal_accel
    nominal = Framework(
        law=law, topology=top, agents=agents, tracker=NominalTracker(), q0=q0, p0=p0
    )
    for case in (fw, nominal):
        module, _, _ = _loop(case, [case.tracker.controller_for(agents[0])], delay=False)
        assert module.ideal_accel.__wrapped__ is shared, type(case.tracker).__name__
    if topology_kind == "proximity":
        # a Verlet list finds the same graphs: the same runs to the last bit
        top = ProximityTopology(radius=law.proximity_radius, skin=0.3 * law.proximity_radius)
        again = simulate_ideal(law, q0, p0, topology=top, t_final=2.0, h=1e-3, record_every=10)
        np.testing.assert_array_equal(again.q, ideal.q)
        np.testing.assert_array_equal(again.p, ideal.p)
        fw = Framework(
            law=law, topology=top, agents=agents, tracker=L1Tracker(T_s=1e-3), q0=q0, p0=p0
        )
        res = simulate_framework(fw, t_final=2.0, h=1e-3, record_every=10)
        for name in ("q_ideal", "p_ideal", "x", "u"):
            np.testing.assert_array_equal(res.signals[name], runs[0].signals[name], err_msg=name)


def _l1_error(T_s, k, h=1e-4):
    n = 6
    q0, p0 = _states(n, seed=5)
    agents = heterogeneous(NonAffineAgent(), n, seed=6)
    fw = Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=k, T_s=T_s),
        q0=q0,
        p0=p0,
    )
    res = simulate_framework(fw, t_final=4.0, h=h, record_every=20)
    return float(res.tracking_error().max())


@pytest.mark.slow
def test_tracking_bound_shrinks_with_T_s_and_k():
    by_ts = [_l1_error(T_s, 100.0) for T_s in (4e-3, 1e-3, 1e-4)]
    by_k = [_l1_error(1e-4, k) for k in (10.0, 40.0, 160.0)]
    print("max ||q - q_id|| vs T_s:", by_ts, "vs k:", by_k)
    assert by_ts[0] > by_ts[1] > by_ts[2]
    assert by_k[0] > by_k[1] > by_k[2]


def test_divergence_names_the_agent():
    n = 4
    q0, p0 = _states(n)
    agents = [NonAffineAgent()] * n
    fw = Framework(
        law=Consensus(),
        topology=cycle(n),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3),
        q0=q0,
        p0=p0,
        x0=np.column_stack([q0, p0 * 1e7, np.zeros((n, 2))]),
    )
    with pytest.raises(SimulationError, match=r"agent \d, state x\[\d\]") as info:
        simulate_framework(fw, t_final=0.1, h=1e-3)
    assert info.value.agent in range(n)
    res = simulate_framework(fw, t_final=0.1, h=1e-3, throw=False)
    assert res.status == "diverged" and "agent" in res.message


def test_bad_framework_inputs():
    q0, p0 = _states(4)
    with pytest.raises(ShapeError, match="'agents'"):
        Framework(
            law=Consensus(),
            topology=cycle(4),
            agents=[NonAffineAgent()] * 3,
            tracker=L1Tracker(),
            q0=q0,
            p0=p0,
        )
    with pytest.raises(ShapeError, match="'agents'"):
        Framework(
            law=Consensus(),
            topology=cycle(4),
            agents=[NonAffineAgent(dim=3)] * 4,
            tracker=L1Tracker(),
            q0=q0,
            p0=p0,
        )


def test_multirate_ideal_network_is_the_ideal_run_with_the_large_step():
    n = 8
    law = FlockingAlgorithm2()
    rng = np.random.default_rng(4)
    q0 = rng.uniform(-12, 12, size=(n, 2))
    p0 = rng.normal(size=(n, 2))
    top = ProximityTopology(radius=law.proximity_radius)
    agents = scenario_agents(n)
    H, m = 1e-3, 10
    ideal = simulate_ideal(law, q0, p0, topology=top, t_final=2.0, h=H, record_every=10)
    fw = Framework(law=law, topology=top, agents=agents, tracker=L1Tracker(T_s=1e-4), q0=q0, p0=p0)
    multi = simulate_framework(fw, t_final=2.0, h=H / m, ideal_every=m, record_every=m * 10)
    single = simulate_framework(fw, t_final=2.0, h=H / m, record_every=m * 10)
    np.testing.assert_array_equal(multi.q_ideal, ideal.q)
    np.testing.assert_array_equal(multi.p_ideal, ideal.p)
    # the real agents follow the interpolated ideal states: as accurate as the single rate
    diff = np.max(np.abs(multi.q - single.q))
    scale = float(single.tracking_error().max())
    print("multirate vs single rate: max |q_multi - q_single| =", diff, "tracking bound", scale)
    assert diff < 0.05 * scale
    with pytest.raises(ValidationError, match="'ideal_every'"):
        simulate_framework(fw, t_final=2.0, h=H / m, ideal_every=3)


def test_trackers_of_different_compiled_structure_are_refused():
    # the loop is compiled with agent 0's controller constants; an agent whose nominal
    # input matrix is not diagonal needs the full-matrix path and must not silently run
    # agent 0's diagonal one
    def agent_f(t, x, u, p):
        return np.concatenate((x[2:4], u))

    diag = UserAgent(f=agent_f, dim=2, nominal=(np.zeros((2, 2)), 2.0 * np.eye(2)))
    full = UserAgent(f=agent_f, dim=2, nominal=(np.zeros((2, 2)), [[2.0, 0.5], [0.0, 2.0]]))
    fw = Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(2),
        agents=[diag, full],
        tracker=L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3),
        q0=[[0.0, 0.0], [1.0, 0.0]],
        p0=np.zeros((2, 2)),
    )
    with pytest.raises(ValidationError, match=r"agent 1's controller differs in .*dg"):
        simulate_framework(fw, t_final=0.01, h=1e-3)


def _plain_python_helper(v):
    return v


def test_an_agent_numba_cannot_compile_is_named():
    # the trial call runs it in plain Python; Numba then refuses the plain helper, and
    # the error names the agent function, as for a single plant
    def calls_helper(t, x, u, p):
        return np.concatenate((x[2:4], _plain_python_helper(u)))

    agents = [
        UserAgent(f=calls_helper, dim=2, nominal=(np.zeros((2, 2)), np.eye(2))) for _ in range(2)
    ]
    fw = Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(2),
        agents=agents,
        tracker=NominalTracker(a_m=-10.0),
        q0=[[0.0, 0.0], [1.0, 0.0]],
        p0=np.zeros((2, 2)),
    )
    with pytest.raises(
        CompilationError, match=r"agent function 'calls_helper'.*_plain_python_helper"
    ):
        simulate_framework(fw, t_final=0.01, h=1e-3)


def _framework_modules(prefix: str) -> set:
    return {name for name in sys.modules if name.startswith(f"l1coord_loop_framework_{prefix}_")}


def test_trackers_compiled_together_run_as_their_own_loops_bit_for_bit():
    n = 5
    q0, p0 = _states(n, seed=11)
    # two affine kinds (MRAC needs affine agents), so the kind dispatch runs too
    agents = heterogeneous(VaryingGainAgent(), 3, seed=12) + heterogeneous(
        InternalDynamicsAgent(), n - 3, seed=13
    )
    trackers = (L1Tracker(T_s=1e-3), NominalTracker(), MRACTracker())
    prefix = "l1outputfeedback_nominalcontroller_mracvelocitycontroller"
    before = _framework_modules(prefix)
    finals = []
    for tracker in trackers:
        fw = Framework(
            law=Consensus(gamma=1.5),
            topology=cycle(n),
            agents=agents,
            tracker=tracker,
            q0=q0,
            p0=p0,
        )
        together = simulate_framework(
            fw, t_final=0.5, h=1e-3, record_every=10, compile_with=trackers
        )
        # the first run compiles the one loop of the three trackers; the others reuse it
        assert len(_framework_modules(prefix) - before) == 1
        alone = simulate_framework(fw, t_final=0.5, h=1e-3, record_every=10)
        assert together.ok and alone.ok
        for name in ("q_ideal", "p_ideal", "x", "u"):
            np.testing.assert_array_equal(together.signals[name], alone.signals[name], name)
        finals.append(together.x[-1])
    # and the trackers' runs differ: the loop ran each one's own kernels
    assert not np.array_equal(finals[0], finals[1])
    assert not np.array_equal(finals[1], finals[2])


def test_compile_with_must_name_trackers_including_the_frameworks():
    n = 4
    q0, p0 = _states(n)
    fw = Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=heterogeneous(NonAffineAgent(), n, seed=1),
        tracker=L1Tracker(T_s=1e-3),
        q0=q0,
        p0=p0,
    )
    with pytest.raises(ValidationError, match="argument 'compile_with': expected trackers incl"):
        simulate_framework(fw, t_final=0.01, h=1e-3, compile_with=(NominalTracker(),))
    with pytest.raises(ParameterTypeError, match="argument 'compile_with': expected a list"):
        simulate_framework(fw, t_final=0.01, h=1e-3, compile_with="l1")
    with pytest.raises(ParameterTypeError, match="argument 'compile_with': expected trackers"):
        simulate_framework(fw, t_final=0.01, h=1e-3, compile_with=(fw.tracker, "nominal"))
