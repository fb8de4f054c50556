"""Chapter 3 on the compiled engine against the SciPy reference and exact identities.

Oracles: :func:`l1coord.ltv.simulate_reference` (solve_ivp, rtol 1e-10, continuous control);
the engine holds ``u`` over each step, so the two differ by ``O(h)`` and the difference must
halve when ``h`` halves.  The estimator identities are exact for a perfect predictor.
"""

import math

import numpy as np
import pytest
import scipy.linalg

from l1coord.ltv import (
    DisturbanceEstimator,
    LTVPlant,
    NumericalDifferentiation,
    TrackingDesign,
    estimate_identity,
    examples,
    simulate_reference,
)
from l1coord.ltv.engine import LTVEnginePlant, build_controller, foh_matrices
from l1coord.references import Constant
from l1coord.sim import simulate

T_FINAL = 3.0
T_S = 0.02


@pytest.fixture(scope="module")
def example():
    ex = examples.two_state(omega=1.0)  # the structure the scenarios compile
    return ex, ex.design()


def _controller(ex, design, variant):
    grid = np.arange(0.0, T_FINAL + 0.05, 0.01)
    est = ex.estimator(T_s=T_S) if variant == "estimate" else None
    tr = TrackingDesign(design, ex.output) if variant == "track" else None
    return build_controller(
        design, variant, grid, T_s=None if est else T_S, tracking=tr, estimator=est
    ), est


def _engine(ex, ctrl, h, r=0.0, plant=None, record_every=None):
    plant = LTVEnginePlant(ex.plant, ex.x0) if plant is None else plant
    return simulate(
        plant,
        ctrl,
        Constant([r]),
        t_final=T_FINAL,
        h=h,
        record_every=record_every or int(round(T_S / h)),
    )


@pytest.mark.parametrize("variant", ["cancel", "no_cancellation", "frozen", "track", "estimate"])
def test_engine_converges_to_solve_ivp_at_first_order(example, variant):
    ex, design = example
    ctrl, est = _controller(ex, design, variant)
    r = 1.0 if variant == "track" else 0.0
    errs = []
    for h in (2e-3, 1e-3):
        res = _engine(ex, ctrl, h, r)
        ref = simulate_reference(
            ex.plant,
            ctrl.table,
            ex.x0,
            (0.0, T_FINAL),
            t_eval=res.time,
            reference=[r],
            estimator=est,
        )
        errs.append(float(np.abs(res["x"] - ref.x).max()))
    print(variant, errs)
    # zero-order hold of u: |x_engine - x| = O(h); stated tolerance 1 |x0| per unit h
    assert errs[1] < 1.0 * 1e-3 * np.abs(ex.x0).max()
    assert 1.7 < errs[0] / errs[1] < 2.3


def test_engine_estimate_matches_reference_between_samples(example):
    ex, design = example
    ctrl, est = _controller(ex, design, "estimate")
    res = _engine(ex, ctrl, 1e-3, record_every=1)
    mid = np.abs((res.time / T_S) % 1.0 - 0.5) < 1e-6  # away from the switching instants
    ref = simulate_reference(
        ex.plant, ctrl.table, ex.x0, (0.0, T_FINAL), t_eval=res.time[mid], estimator=est
    )
    assert np.abs(res["d_hat"][mid] - ref.d_hat).max() < 1e-5
    # the estimate is the exact weighted average of d over the previous period
    samples = (np.abs((res.time / T_S) - np.rint(res.time / T_S)) < 1e-9) & (res.time > 0)
    ident = estimate_identity(est, ex.plant.d, res.time[samples])
    assert np.abs(res["d_hat"][samples] - ident).max() < 1e-5


def _two_state_callables(d):
    def A(t):
        return np.array(
            [[-0.5 + 0.3 * np.sin(t), 1 + 0.4 * np.cos(t)], [1 + 0.5 * np.sin(t), 0.2 * np.cos(t)]]
        )

    def B(t):
        return np.array([[0.0 * t], [1 + 0.2 * np.sin(t)]])

    return LTVPlant.from_callables(
        A, B, d, differentiation=NumericalDifferentiation("cauchy", step=0.5, points=32)
    )


def test_callables_path_matches_symbolic_kernel(example):
    ex, design = example

    def d(t):
        return np.array([0.1 * np.sin(2 * t), 0.5 + 0.3 * np.cos(1.5 * t)])

    plant = _two_state_callables(d)
    tab = LTVEnginePlant(plant, ex.x0, grid=(0.0, T_FINAL + 0.1, 0.01))
    sym = LTVEnginePlant(ex.plant, ex.x0)
    rng = np.random.default_rng(0)
    for _ in range(20):  # Hermite error <= dt^4/384 max|f''''| ~ 3e-11 here
        t, x, u = rng.uniform(0, T_FINAL), rng.normal(size=2), rng.normal(size=1)
        np.testing.assert_allclose(tab.derivative(t, x, u), sym.derivative(t, x, u), atol=1e-9)
    ctrl, _ = _controller(ex, design, "cancel")
    a = _engine(ex, ctrl, 1e-3, plant=tab)
    b = _engine(ex, ctrl, 1e-3, plant=sym)
    assert np.abs(a["x"] - b["x"]).max() < 1e-8


def test_generated_source_is_the_plant():
    ex = examples.three_state(omega=0.25, amplitude=0.4, disturbance_scale=0.7)
    plant = LTVEnginePlant(ex.plant, ex.x0)
    ns = {"math": math}
    exec(plant.source, ns)
    f = ns["ltv_sympy_derivative"]
    rng = np.random.default_rng(1)
    for _ in range(10):
        t, x, u = rng.uniform(0, 10), rng.normal(size=3), rng.normal(size=1)
        dx = np.zeros(3)
        f(t, x, u, plant.params, dx)
        want = (
            ex.plant.A(t) @ x
            + np.asarray(ex.plant.B(t)).reshape(3, 1) @ u
            + np.asarray(ex.plant.d(t)).ravel()
        )
        np.testing.assert_allclose(dx, want, rtol=1e-13, atol=1e-13)
        off = LTVEnginePlant(ex.plant, ex.x0, disturbance=False)
        f(t, x, u, off.params, dx)
        np.testing.assert_allclose(dx, want - np.asarray(ex.plant.d(t)).ravel(), atol=1e-13)
    # other coefficients, same structure: same kernel source (one compiled loop)
    other = LTVEnginePlant(examples.three_state(omega=0.5, amplitude=0.6).plant, ex.x0)
    assert other.source == plant.source and not np.array_equal(other.params, plant.params)


def test_constant_disturbance_estimate_is_exp_As_Ts_d_in_engine():
    d0 = np.array([0.3, -0.2])
    plant = _two_state_callables(lambda t: d0 + 0.0 * t)
    ex = examples.two_state(omega=1.0)
    design = type(ex.design())(plant, ex.polynomials, horizon=(0.0, T_FINAL), check_points=61)
    A_s = np.array([[-8.0, 1.0], [0.0, -12.0]])  # not diagonal: exercises the full matrices
    est = DisturbanceEstimator(A_s, T_S, filter_bandwidth=20.0, filter_order=2)
    grid = np.arange(0.0, T_FINAL + 0.05, 0.01)
    ctrl = build_controller(design, "estimate", grid, estimator=est)
    res = simulate(
        LTVEnginePlant(plant, ex.x0, grid=(0.0, T_FINAL + 0.1, 0.01)),
        ctrl,
        Constant([0.0]),
        t_final=T_FINAL,
        h=1e-3,
        record_every=20,
    )
    want = scipy.linalg.expm(A_s * T_S) @ d0
    later = res.time >= 2 * T_S - 1e-12
    # exact for a perfect predictor; the first-order-hold predictor adds O(h^2 max|g''|)
    assert np.abs(res["d_hat"][later] - want).max() < 1e-5
    assert np.all(res["d_hat"][0] == 0.0)


def test_foh_matrices_closed_form():
    a, h = -3.0, 0.1
    E, Phi, G1 = foh_matrices(np.array([[a]]), h)
    assert E[0, 0] == pytest.approx(math.exp(a * h), rel=1e-14)
    assert Phi[0, 0] == pytest.approx((math.exp(a * h) - 1) / a, rel=1e-13)
    # integral_0^h e^(a (h - s)) s ds = (e^(a h) - 1 - a h) / a^2
    assert G1[0, 0] == pytest.approx((math.exp(a * h) - 1 - a * h) / a**2, rel=1e-12)
