"""The compiled loop agrees with the same kernels run as plain Python (JIT off).

Numba reads NUMBA_DISABLE_JIT at import, so the plain path runs in a
subprocess.  Agreement is to a stated tolerance, not bit for bit: libm and
summation order may differ between compiled and interpreted code.
"""

import json
import os
import subprocess
import sys

import numpy as np

from l1coord import scenarios
from l1coord.scenarios.ch2 import build_ch2
from l1coord.sim import simulate

TOL = 1e-9  # relative to the signal's magnitude, over 2,000 steps

SCRIPT = """
import json, sys
import numpy as np
from l1coord import scenarios
from l1coord.scenarios.ch2 import build_ch2
from l1coord.sim import simulate
from l1coord.sim.codegen import jit_disabled
spec = scenarios.make("ch2-mimo", t_final=0.02, record_every=1)
plant, ctrl, ref = build_ch2(dict(spec.values))
res = simulate(plant, ctrl, ref, t_final=0.02)
print(json.dumps({"jit_disabled": jit_disabled(), "x": res["x"].tolist(),
                  "u": res["u"].tolist(), "sigma_hat": res["sigma_hat"].tolist()}))
"""


def test_compiled_equals_plain_python():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    plain = json.loads(proc.stdout.strip().splitlines()[-1])
    assert plain["jit_disabled"] is True
    spec = scenarios.make("ch2-mimo", t_final=0.02, record_every=1)
    plant, ctrl, ref = build_ch2(dict(spec.values))
    res = simulate(plant, ctrl, ref, t_final=0.02)
    assert res.attrs["jit"] is True
    for name in ("x", "u", "sigma_hat"):
        ours = res[name]
        theirs = np.array(plain[name])
        scale = max(1.0, np.max(np.abs(theirs)))
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=TOL * scale, err_msg=name)
    # the run is not trivial: the adaptive law is active
    assert np.max(np.abs(res["sigma_hat"])) > 1e-3


_FLOCK = """
import numpy as np
from l1coord import scenarios
from l1coord.cooperative import FlockingAlgorithm2
from l1coord.framework import Framework, simulate_framework
from l1coord.graphs import ProximityTopology
from l1coord.potentials import FlockingParams
from l1coord.scenarios.framework_scenarios import _trackers, initial_rng, make_agents
from l1coord.scenarios.network import grid_positions


def flock_run():
    # ch6-flocking-switching with 4 agents: a proximity law, its neighbour search, L1
    values = scenarios.make("ch6-flocking-switching", n_agents=4).sampled_values(None)
    rng = initial_rng(None)
    q0 = grid_positions(4, values["spacing"], values["jitter"], rng)
    p0 = rng.uniform(-values["speed"], values["speed"], q0.shape)
    agents = make_agents(values, "affine", 4, None)
    fw = Framework(
        law=FlockingAlgorithm2(FlockingParams(c1=values["c1"])),
        topology=ProximityTopology(FlockingParams().r),
        agents=agents,
        tracker=_trackers(values, agents)["l1"],
        q0=q0,
        p0=p0,
        K_q=values["K_q"],
        leader=np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]),
    )
    return simulate_framework(fw, t_final=0.003, h=1e-4, record_every=1)
"""


def test_the_framework_loop_compiled_equals_plain_python():
    script = _FLOCK + (
        "import json\nfrom l1coord.sim.codegen import jit_disabled\nres = flock_run()\n"
        "print(json.dumps({'jit_disabled': jit_disabled(), 'q_ideal': res.q_ideal.tolist(),"
        " 'x': res.x.tolist()}))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    plain = json.loads(proc.stdout.strip().splitlines()[-1])
    assert plain["jit_disabled"] is True
    ns: dict = {}
    exec(_FLOCK, ns)
    res = ns["flock_run"]()
    for name in ("q_ideal", "x"):
        ours = getattr(res, name)
        theirs = np.array(plain[name])
        scale = max(1.0, np.max(np.abs(theirs)))
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=TOL * scale, err_msg=name)
    # the run is not trivial: the agents move and the ideal ones interact
    assert np.max(np.abs(res.q_ideal[-1] - res.q_ideal[0])) > 1e-4
