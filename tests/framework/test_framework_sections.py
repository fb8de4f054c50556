"""The single-thread framework loop's per-agent sections, compiled without reference
counting for the library's kernels and with it for a user's.

Oracles: the two compilations of the same loop give the same run bit for bit; a run
leaves no allocation of Numba's runtime behind (its own allocation counters, in a fresh
process where they are switched on).
"""

import copy
import os
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
from _linear_agents import linear_agent, scenario_agents

from l1coord.framework import Framework, L1Tracker, simulate_framework
from l1coord.framework import core as framework_core
from l1coord.graphs import cycle
from l1coord.models.agents import UserAgent


def _framework(agents, seed=4):
    n = len(agents)
    rng = np.random.default_rng(seed)
    from l1coord.cooperative import Consensus

    return Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=1e-3),
        q0=rng.normal(size=(n, 2)),
        p0=rng.normal(size=(n, 2)),
    )


def test_library_kernels_run_uncounted_and_a_users_kernel_counted():
    user_agent = UserAgent(f=linear_agent, dim=2, nominal=(-10 * np.eye(2), 2 * np.eye(2)))
    for agents, counted in ((scenario_agents(4), False), ([user_agent] * 4, True)):
        fw = _framework(agents)
        family = [fw.tracker.controller_for(fw.agents[0])]
        module, _, _ = framework_core._loop(fw, family, delay=False)
        assert ("_counted" in module.__name__) is counted
        assert ("_nrt=False" in pathlib.Path(module.__file__).read_text()) is not counted
        res = simulate_framework(fw, t_final=0.05, h=1e-3)
        assert res.status == "success"
        # the parallel loop's sections likewise
        module, _, _ = framework_core._loop(fw, family, delay=False, parallel=True)
        assert ("_counted" in module.__name__) is counted
    # a controller class of the user's (here a subclass of the library's) counts too
    lib = _framework(scenario_agents(2))
    controller = copy.copy(lib.tracker.controller_for(lib.agents[0]))
    users = type("UsersL1", (type(controller),), {"__module__": "users"})
    object.__setattr__(controller, "__class__", users)  # (a frozen dataclass)
    derivatives = [a.derivative_kernel() for a in lib.agents]
    own = lib.tracker.controller_for(lib.agents[0])
    assert framework_core._uncounted(derivatives, [own], [own.kernels()])
    assert not framework_core._uncounted(derivatives, [controller], [controller.kernels()])


def test_counted_and_uncounted_sections_give_the_same_run_bit_for_bit(monkeypatch):
    # the same loop compiled both ways (the scenarios' agents under L1)
    fw = _framework(scenario_agents(5))
    a = simulate_framework(fw, t_final=0.3, h=1e-3, record_every=5)
    with monkeypatch.context() as m:
        m.setattr(framework_core, "_uncounted", lambda *args: False)
        b = simulate_framework(fw, t_final=0.3, h=1e-3, record_every=5)
    assert np.abs(a.x[-1] - a.x[0]).max() > 1e-3  # the agents moved
    for name in ("q_ideal", "p_ideal", "x", "u"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])


def test_a_run_leaves_no_allocation_behind():
    # Numba's runtime counts its allocations and frees when NUMBA_NRT_STATS is set before
    # it is imported; a section that kept a reference it did not count, or an array it
    # did not free, would leave the counts apart after the run
    script = textwrap.dedent(
        """
        import sys
        sys.path.insert(0, {tests!r})
        import numpy as np
        from numba.core.runtime import rtsys
        from _linear_agents import linear_agent, scenario_agents
        from test_framework_sections import _framework
        from l1coord.models.agents import UserAgent
        from l1coord.framework import simulate_framework

        user = UserAgent(f=linear_agent, dim=2, nominal=(-10 * np.eye(2), 2 * np.eye(2)))
        for agents in (scenario_agents(4), [user] * 4):
            fw = _framework(agents)
            simulate_framework(fw, t_final=0.01, h=1e-3)  # compile or load
            a = rtsys.get_allocation_stats()
            res = simulate_framework(fw, t_final=0.5, h=1e-3)
            del res
            b = rtsys.get_allocation_stats()
            assert b.alloc - a.alloc > 0, (a, b)  # the counters count
            assert b.alloc - a.alloc == b.free - a.free, (a, b)
            assert b.mi_alloc - a.mi_alloc == b.mi_free - a.mi_free, (a, b)
        print("ok")
        """
    ).format(tests=os.path.dirname(os.path.dirname(__file__)) + "/framework")
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    env["PYTHONPATH"] = (
        os.path.dirname(os.path.dirname(__file__)) + os.pathsep + env.get("PYTHONPATH", "")
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-2000:]
