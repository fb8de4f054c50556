"""Users' plain Python plants: both signatures, scripts run as __main__, and fresh compiles."""

import os
import subprocess
import sys
import textwrap

import numpy as np

from l1coord.l1 import L1OutputFeedback
from l1coord.models import LinearPlant, Plant
from l1coord.references import Sinusoid
from l1coord.sim import simulate


def first_order_returning(t, x, u, p):
    return np.array([p[0] * x[0] + 2.0 * u[0]])


def first_order_inplace(t, x, u, p, dx):
    dx[0] = p[0] * x[0] + 2.0 * u[0]


def _ctrl():
    return L1OutputFeedback(A_m=-np.eye(1) * 5, B_m=2 * np.eye(1), W=-np.eye(1), k=30.0, T_s=1e-3)


def test_both_signatures_match_the_library_linear_plant():
    ref = Sinusoid(size=1, frequency=2.0)
    runs = []
    for f in (first_order_returning, first_order_inplace):
        plant = Plant(f=f, n_states=1, n_inputs=1, output=(0,), params=[-1.0])
        runs.append(simulate(plant, _ctrl(), ref, t_final=1.0))
    lin = simulate(LinearPlant([[-1.0]], [[2.0]]), _ctrl(), ref, t_final=1.0)
    np.testing.assert_allclose(runs[0]["x"], lin["x"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(runs[1]["x"], lin["x"], rtol=1e-12, atol=1e-14)
    # the L1 loop tracks despite the plant's pole at -1 instead of the model's -5
    assert np.max(np.abs(lin["y"][500:] - lin["y_des"][500:])) < 0.05


SCRIPT = """
import numpy as np
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Plant
from l1coord.references import Constant
from l1coord.sim import simulate

def plant(t, x, u, p):
    return np.array([-x[0] + GAIN * u[0]])

res = simulate(Plant(f=plant, n_states=1, n_inputs=1, output=(0,)),
               L1OutputFeedback(A_m=-np.eye(1), B_m=np.eye(1), W=-np.eye(1), k=10.0, T_s=1e-3),
               Constant([1.0]), t_final=0.01)
print(repr(float(res["x"][-1, 0])), res.attrs["timing"]["compile_s"] > 0)
"""


def test_script_plant_edits_compile_fresh(tmp_path):
    """A plant defined in a script (__main__) is copied into the loop; editing it recompiles."""
    env = dict(os.environ)  # the suite's cache directories, and this checkout's sources first
    src = os.path.join(os.path.dirname(__file__), os.pardir, os.pardir, "src")
    env["PYTHONPATH"] = os.path.abspath(src) + os.pathsep + env.get("PYTHONPATH", "")
    script = tmp_path / "myplant.py"
    outs = []
    for gain in ("1.0", "3.0"):
        text = SCRIPT.replace("GAIN * u[0]", f"{gain} * u[0]")
        script.write_text(textwrap.dedent(text))
        proc = subprocess.run(
            [sys.executable, str(script)],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
            cwd=tmp_path,
        )
        assert proc.returncode == 0, proc.stderr
        outs.append(float(proc.stdout.split()[0]))
    # independent oracle: with yhat(0) = y(0) = 0 and sigma_hat(0) = 0, the first 1 ms of
    # x' = -x + g u has u = r = 1 held, the later samples adapt; the two gains must differ
    assert outs[0] != outs[1]
    # and a rerun of the unchanged (second) script reproduces its result bit for bit
    proc = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        cwd=tmp_path,
    )
    assert float(proc.stdout.split()[0]) == outs[1]


LOADER = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("plant_not_in_sys_modules", sys.argv[1])
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)  # a module object that sys.modules does not hold
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Plant
from l1coord.references import Sinusoid
from l1coord.sim import simulate
plant = Plant(f=mod.f, n_states=2, n_inputs=1, output=(0,), params=[1.0])
ctrl = L1OutputFeedback(A_m=[[-20.0]], B_m=[[1.0]], W=[[-1.0]], k=60.0, T_s=1e-3)
res = simulate(plant, ctrl, Sinusoid(size=1, amplitude=0.5, frequency=2.0), t_final=0.1)
print(repr(float(res["x"][-1, 0])))
"""

PLANT_MODULE = """
import numpy as np

def f(t, x, u, p):
    return np.concatenate((-p[0] * x[:1] + u, np.tanh(x[1:]) - x[1:]))
"""


def test_plant_of_a_module_outside_sys_modules_loads_from_the_cache(tmp_path):
    """A plant from a module loaded by importlib (not in sys.modules), run in a second
    process, loads the first one's machine code from the cache (it once failed there with
    "No module named '<dynamic>'")."""
    env = dict(os.environ)
    src = os.path.join(os.path.dirname(__file__), os.pardir, os.pardir, "src")
    env["PYTHONPATH"] = os.path.abspath(src) + os.pathsep + env.get("PYTHONPATH", "")
    (tmp_path / "plantmod.py").write_text(PLANT_MODULE)
    (tmp_path / "run.py").write_text(LOADER)
    outs = []
    for _ in range(2):
        proc = subprocess.run(
            [sys.executable, str(tmp_path / "run.py"), str(tmp_path / "plantmod.py")],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
            cwd=tmp_path,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        outs.append(float(proc.stdout.split()[0]))
    assert outs[0] == outs[1]


def test_library_plants_state_the_protocol_and_a_partial_one_is_refused():
    import pytest

    from l1coord.errors import ValidationError
    from l1coord.ltv.engine_plant import LTVEnginePlant
    from l1coord.models import AbstractPlant, Ch2MimoPlant
    from l1coord.models.agents import (
        AbstractAgent,
        InternalDynamicsAgent,
        NonAffineAgent,
        UserAgent,
        VaryingGainAgent,
    )
    from l1coord.models.base import SelectedOutputPlant

    assert AbstractPlant.__abstractmethods__ == {
        "derivative_kernel",
        "output_kernel",
        "exact_step_kernel",
        "exact_step_params",
    }
    agents = (NonAffineAgent, VaryingGainAgent, InternalDynamicsAgent, UserAgent)
    for cls in (Plant, LinearPlant, Ch2MimoPlant, LTVEnginePlant, *agents):
        assert issubclass(cls, AbstractPlant), cls
        assert not cls.__abstractmethods__, cls
    # a plant measuring some of its states, without an exact stepper, declares its
    # dynamics; an agent its dynamics and nominal model; the rest follows (final)
    assert SelectedOutputPlant.__abstractmethods__ == {"derivative_kernel"}
    assert AbstractAgent.__abstractmethods__ == {"derivative_kernel", "nominal_model"}
    assert issubclass(AbstractAgent, SelectedOutputPlant)

    class DerivativeOnly(AbstractPlant):
        def derivative_kernel(self):
            return None

    with pytest.raises(TypeError, match="abstract"):
        DerivativeOnly()
    # a plant without an exact stepper says so when method='exact' asks for one
    for plant in (Ch2MimoPlant(), NonAffineAgent(), Plant(first_order_inplace, 1, 1, (0,))):
        assert plant.exact_step_kernel() is None
        with pytest.raises(ValidationError, match=f"{type(plant).__name__} has no exact stepper"):
            plant.exact_step_params(1e-3)
    assert LinearPlant([[-1.0]], [[2.0]]).exact_step_kernel() is not None
