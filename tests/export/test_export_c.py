"""The exported C controller against the simulation of the same design.

Two independent comparisons, both step for step:

* **replay**: the C ``step`` (compiled as a shared library, loaded with ctypes) is
  fed the measurements ``y`` and references ``r`` that :func:`l1coord.sim.simulate`
  recorded at every step; its control must be the recorded ``u``.  The inputs are
  exactly the engine's, so this isolates the controller: any difference in operation
  order or constants shows at the first step where it matters.
* **closed loop**: the C ``step`` drives the scenario's plant, integrated with the
  engine's own stepper over the plant's kernels; the whole control and output
  sequences must be the simulation's.
"""

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.export import to_c
from l1coord.export.check import closed_loop, deviation, replay
from l1coord.export.designs import scenario_design
from l1coord.framework import L1Tracker
from l1coord.l1 import L1ProjectionStateFeedback
from l1coord.l1.projection import ProjectionBound
from l1coord.models import LinearPlant
from l1coord.models.agents import NonAffineAgent
from l1coord.references import Sinusoid
from l1coord.sim import simulate

#: The double export's bound (the issue's requirement; measured: 0, bit for bit).
DOUBLE_TOL = 1e-12
#: Bounds of the float export in closed loop over the full horizon (docs/export.md
#: states the measured values: ch2-mimo u 2.1e-4, y 6.5e-5; l1-state-feedback
#: u 6.6e-2, y 6.2e-4).
FLOAT_CH2 = {"u": 1e-3, "y": 3e-4}
FLOAT_SF = {"u": 0.2, "y": 3e-3}


def _run(design, t_final=None):
    t_final = design.t_final if t_final is None else t_final
    res = simulate(
        design.plant,
        design.controller,
        design.reference,
        t_final=t_final,
        h=design.h,
        method=design.method,
        record_every=1,
    )
    assert res.ok, res.message
    return res


@pytest.fixture(scope="module")
def ch2():
    design = scenario_design(scenarios.get("ch2-mimo"))
    return design, _run(design)


@pytest.fixture(scope="module")
def sf():
    design = scenario_design(scenarios.get("l1-state-feedback"))
    return design, _run(design)


def test_ch2_double_export_equals_the_simulation_over_the_full_horizon(ch2):
    design, res = ch2
    assert design.t_final == 10.0 and res["u"].shape == (1_000_001, 2)
    ex = to_c(design.controller, design.h)
    assert ex.sample_steps == 1 and ex.h == 1e-5
    u = replay(ex, res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL
    loop = closed_loop(ex, design.plant, design.reference, t_final=design.t_final)
    assert deviation(loop["u"], res["u"]) <= DOUBLE_TOL
    assert deviation(loop["y"], res["y"]) <= DOUBLE_TOL
    # the sequence is not trivial: u moves over the run and the plant is driven
    assert np.ptp(res["u"][:, 0]) > 0.1 and np.ptp(res["u"][:, 1]) > 0.1


def test_the_replay_check_detects_another_design(ch2):
    design, res = ch2
    n = 20_001
    other = to_c(scenario_design(scenarios.get("ch2-mimo").replace(k=81.0)).controller)
    u = replay(other, res["y"][:n], res["r"][:n])
    assert deviation(u, res["u"][:n]) > 1e-6


def test_ch2_float_export_stays_within_its_stated_bound(ch2):
    design, res = ch2
    ex = to_c(design.controller, design.h, precision="float")
    assert "typedef float l1c_real;" in ex.header
    loop = closed_loop(ex, design.plant, design.reference, t_final=design.t_final)
    du, dy = deviation(loop["u"], res["u"]), deviation(loop["y"], res["y"])
    assert du <= FLOAT_CH2["u"] and dy <= FLOAT_CH2["y"], (du, dy)
    assert du > 1e-8  # single precision really is used


def test_l1_state_feedback_double_export_equals_the_simulation(sf):
    design, res = sf
    lay = design.controller.layout()
    assert lay.sizes["q"] == 1 and lay.sizes["n2"] > 0  # unmatched, dynamic compensator
    ex = to_c(design.controller, design.h)
    assert ex.sample_steps == 10  # T_s = 1e-3, h = 1e-4: the law runs every 10th step
    u = replay(ex, res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL
    loop = closed_loop(ex, design.plant, design.reference, t_final=design.t_final)
    assert deviation(loop["u"], res["u"]) <= DOUBLE_TOL
    assert deviation(loop["y"], res["y"]) <= DOUBLE_TOL
    # the adaptation instants show: u is piecewise shaped at the T_s grid
    assert np.ptp(res["u"]) > 1.0


def test_l1_state_feedback_float_export_stays_within_its_stated_bound(sf):
    design, res = sf
    ex = to_c(design.controller, design.h, precision="float")
    loop = closed_loop(ex, design.plant, design.reference, t_final=design.t_final)
    du, dy = deviation(loop["u"], res["u"]), deviation(loop["y"], res["y"])
    assert du <= FLOAT_SF["u"] and dy <= FLOAT_SF["y"], (du, dy)


A3 = np.array([[-2.0, 1.0, 0.5], [0.3, -3.0, 1.0], [-1.0, 0.4, -4.0]])
B3 = np.array([[0.2], [1.0], [-0.5]])
C3 = np.array([[1.0, 0.5, 0.0]])


@pytest.mark.parametrize("unmatched", ["dc", "none"])
def test_static_and_no_unmatched_compensation_equal_the_simulation(unmatched):
    from l1coord.l1 import L1StateFeedback

    ctrl = L1StateFeedback(
        A_m=A3,
        B_m=B3,
        C=C3,
        K=30.0,
        T_s=4e-3,
        omega_0=1.5,
        omega_range=(1.0, 2.0),
        unmatched=unmatched,
    )
    plant = LinearPlant(
        A3 + np.array([[0.4, 0.0, -0.3], [0.0, 0.5, 0.0], [0.2, 0.0, 0.3]]),
        1.8 * B3,
        c=[0.3, -0.2, 0.5],
        x0=[0.2, -0.1, 0.3],
    )
    ref = Sinusoid(size=1, frequency=3.0)
    res = simulate(plant, ctrl, ref, t_final=0.4, h=1e-3, method="exact", record_every=1)
    assert ctrl.layout().sizes["q"] == 2
    u = replay(to_c(ctrl, 1e-3), res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL
    assert np.ptp(res["u"]) > 0.05


def test_matched_only_design_equals_the_simulation():
    from l1coord.l1 import L1StateFeedback

    ctrl = L1StateFeedback(
        A_m=np.array([[-4.0]]), B_m=np.array([[2.0]]), C=np.array([[1.0]]), K=30.0, T_s=2e-3
    )
    plant = LinearPlant(np.array([[-1.0]]), np.array([[2.5]]), x0=[0.3])
    res = simulate(plant, ctrl, Sinusoid(size=1), t_final=0.4, h=5e-4, record_every=1)
    assert ctrl.layout().sizes["q"] == 0
    u = replay(to_c(ctrl, 5e-4), res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL
    assert np.ptp(res["u"]) > 0.1


def test_projection_law_equals_the_simulation():
    A_m = np.array([[0.0, 1.0], [-25.0, -10.0]])
    b = np.array([0.0, 1.0])
    ctrl = L1ProjectionStateFeedback(
        A_m=A_m,
        b=b,
        c=np.array([1.0, 0.0]),
        k=60.0,
        Gamma=2e3,
        theta_bound=ProjectionBound(0.03, 0.2),
        sigma_bound=ProjectionBound(0.5, 0.3),
        omega_range=(0.5, 1.5),
        omega_epsilon=0.1,
        T_s=1e-4,
    )
    # the true theta lies far outside the bound, so the projection operator acts
    plant = LinearPlant(A_m + np.outer(b, [-20.0, 4.0]), 1.2 * b[:, None], c=0.8 * b, x0=[0.1, 0.0])
    ref = Sinusoid(size=1, frequency=2.0)
    res = simulate(plant, ctrl, ref, t_final=0.3, h=1e-4, method="exact", record_every=1)
    theta = res["theta_hat"]
    assert np.linalg.norm(theta, axis=1).max() > 0.02  # reaches the projection's layer
    ex = to_c(ctrl)
    assert "l1c_project(" in ex.source  # the operator is translated from its kernel
    u = replay(ex, res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL


def test_framework_tracker_equals_the_engine_controller():
    agent = NonAffineAgent()
    tracker = L1Tracker()
    ctrl = tracker.controller_for(agent)
    ref = Sinusoid(size=4, amplitude=[1.0, 0.5, 1.0, 0.5], frequency=[1.0, 2.0, 1.0, 2.0])
    res = simulate(agent, ctrl, ref, t_final=0.2, h=1e-4, record_every=1)
    ex = to_c(tracker, 1e-4, agent=agent)
    assert ex.n_ref == 4 and "trajectory" in ex.source
    u = replay(ex, res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL
    assert np.ptp(res["u"]) > 0.05


def test_a_multirate_design_adapts_every_T_s_inside_step():
    spec = scenarios.get("ch2-mimo").replace(T_s=4e-5, h=1e-5)
    design = scenario_design(spec)
    res = _run(design, t_final=0.05)
    ex = to_c(design.controller, design.h)
    assert ex.sample_steps == 4 and "#define L1C_SAMPLE_STEPS 4" in ex.header
    u = replay(ex, res["y"], res["r"])
    assert deviation(u, res["u"]) <= DOUBLE_TOL
    # the timing matters: adapting at every step is a different control sequence
    every = scenario_design(scenarios.get("ch2-mimo").replace(T_s=1e-5, h=1e-5))
    assert deviation(_run(every, t_final=0.05)["u"], res["u"]) > 1e-6
