"""The parallel framework loop: the serial loop's results, bit for bit, for any thread count."""

import numba
import numpy as np
import pytest
from _linear_agents import scenario_agents

from l1coord.cooperative import FlockingAlgorithm2
from l1coord.errors import ParameterTypeError
from l1coord.framework import Framework, L1Tracker, simulate_framework
from l1coord.framework.template import PARALLEL_MIN_AGENTS, loop_source
from l1coord.graphs import ProximityTopology


@pytest.fixture
def threads():
    """Set the Numba thread count inside a test and restore it after."""
    before = numba.get_num_threads()
    yield numba.set_num_threads
    numba.set_num_threads(before)


def _framework(n=24, x0=None):
    law = FlockingAlgorithm2()
    rng = np.random.default_rng(5)
    q0 = rng.uniform(-15, 15, size=(n, 2))
    p0 = rng.normal(size=(n, 2))
    return Framework(
        law=law,
        topology=ProximityTopology(radius=law.proximity_radius),
        agents=scenario_agents(n),
        tracker=L1Tracker(T_s=1e-3),
        q0=q0,
        p0=p0,
        x0=x0,
    )


def _signals(res):
    return {k: v for k, v in res.signals.items()}


def test_parallel_loop_equals_serial_loop_for_one_and_two_threads(threads):
    fw = _framework()
    kw = dict(t_final=0.2, h=1e-3, record_every=10)
    serial = simulate_framework(fw, parallel=False, **kw)
    assert serial.attrs["timing"]["parallel"] is False
    runs = []
    for n_threads in (1, 2):
        threads(n_threads)
        runs.append(simulate_framework(fw, parallel=True, **kw))
        assert runs[-1].attrs["timing"]["parallel"] is True
    ref = _signals(serial)
    # the agents moved and adapted: equality below is not between two constant arrays
    assert np.abs(ref["x"][-1] - ref["x"][0]).max() > 1e-3
    assert np.abs(ref["sigma_hat"][-1]).max() > 0
    for res in runs:
        assert res.status == "success"
        for name, arr in ref.items():
            np.testing.assert_array_equal(_signals(res)[name], arr, err_msg=name)


def test_parallel_loop_reports_the_serial_loops_divergence(threads):
    n = 24
    fw0 = _framework(n)
    x0 = fw0.x0.copy()
    x0[[7, 15], 2:4] *= 1e7  # two agents blow up; the first one (7) is reported
    fw = _framework(n, x0=x0)
    serial = simulate_framework(fw, t_final=0.05, h=1e-3, throw=False, parallel=False)
    threads(2)
    par = simulate_framework(fw, t_final=0.05, h=1e-3, throw=False, parallel=True)
    assert serial.status == par.status == "diverged"
    assert par.message == serial.message and "agent 7" in par.message
    np.testing.assert_array_equal(par.x, serial.x)


def test_parallel_is_chosen_by_agent_count_and_checked():
    fw = _framework(8)
    assert 8 < PARALLEL_MIN_AGENTS
    res = simulate_framework(fw, t_final=0.01, h=1e-3)
    assert res.attrs["timing"]["parallel"] is False
    with pytest.raises(ParameterTypeError, match="parallel"):
        simulate_framework(fw, t_final=0.01, h=1e-3, parallel="yes")
    # the parallel template distributes the measurement and the three per-agent sections,
    # nothing else
    src = loop_source(True)
    assert src.count("prange(n)") == 4 and "parallel=True" in src
    assert "prange" not in loop_source(False)
