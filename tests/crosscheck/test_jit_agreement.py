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
