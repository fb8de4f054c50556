"""Chapter 3: adaptive disturbance estimation (piecewise-constant law, derivative filter)."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from l1coord.errors import ValidationError
from l1coord.ltv import (
    DisturbanceEstimator,
    LTVDesign,
    LTVPlant,
    estimator_advance,
    estimator_sample,
    simulate_reference,
    tabulate,
)
from l1coord.ltv import examples as ex


@pytest.fixture(scope="module")
def two():
    e = ex.two_state()
    design = e.design(check_points=51)
    table = tabulate(design, np.linspace(0.0, 3.0, 1501), disturbance="estimate")
    return e, design, table


def test_phi_closed_form():
    A_s = np.array([[-3.0, 1.0], [0.0, -5.0]])
    est = DisturbanceEstimator(A_s, 0.02)
    closed = np.linalg.solve(A_s, scipy.linalg.expm(A_s * 0.02) - np.eye(2))
    assert np.allclose(est.phi(), closed, rtol=1e-12)
    assert np.allclose(
        est.adaptation_matrix(), -np.linalg.solve(closed, scipy.linalg.expm(A_s * 0.02)), rtol=1e-10
    )


def test_constant_disturbance_estimate_is_exact_from_second_sample():
    e = ex.two_state()
    sym = e.plant.differentiation
    d = np.array([0.3, -0.7])
    plant = LTVPlant.from_sympy(sym.A, sym.B, list(d), t=sym.t)
    design = LTVDesign(plant, e.polynomials, horizon=(0.0, 1.0), check_points=21)
    est = DisturbanceEstimator(-10.0 * np.eye(2), 0.05, filter_order=2)
    table = tabulate(design, np.linspace(0.0, 1.0, 501), disturbance="estimate")
    res = simulate_reference(
        plant, table, e.x0, (0.0, 1.0), t_eval=np.arange(0, 1.0001, 0.05), estimator=est
    )
    expected = scipy.linalg.expm(-10.0 * 0.05 * np.eye(2)) @ d  # e^(A_s T_s) d, one step late
    assert np.allclose(res.d_hat[0], 0.0)
    assert np.allclose(res.d_hat[1:], expected, rtol=1e-7, atol=1e-9)
    # xtilde settles at -Phi_s(T_s) d at the samples
    xt = res.xhat - res.x
    assert np.allclose(xt[2:-1], -est.phi() @ d, rtol=1e-6, atol=1e-9)


def test_estimation_error_shrinks_with_T_s(two):
    e, _, table = two
    errors = []
    for T_s in (0.04, 0.02, 0.01):
        est = e.estimator(T_s=T_s)
        te = np.arange(0.0, 3.0 + 1e-9, 0.04)
        res = simulate_reference(e.plant, table, e.x0, (0.0, 3.0), t_eval=te, estimator=est)
        d = e.plant.values("d", res.t)[..., 0]
        errors.append(np.abs(res.d_hat - d)[res.t > 1.0].max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.6 * errors[0]


def test_estimated_cancellation_beats_no_cancellation(two):
    e, design, table = two
    te = np.linspace(0.0, 3.0, 61)
    res = simulate_reference(
        e.plant, table, e.x0, (0.0, 3.0), t_eval=te, estimator=e.estimator(T_s=0.01)
    )
    bare = simulate_reference(
        e.plant, tabulate(design, table.times, disturbance="ignore"), e.x0, (0.0, 3.0), t_eval=te
    )
    late = te > 2.0  # after the estimator and filter transients
    xi = np.abs(design.canonical_state(res.t, res.x))[late].max()
    xi_bare = np.abs(design.canonical_state(bare.t, bare.x))[late].max()
    assert xi < 0.5 * xi_bare


def test_filter_has_unit_dc_gain_and_stated_poles():
    est = DisturbanceEstimator(-np.eye(3), 0.01, filter_bandwidth=7.0, filter_order=3)
    Af, bf = est.filter_matrices()
    assert np.isclose(-np.linalg.solve(Af, bf)[0], 1.0)
    assert np.allclose(np.linalg.eigvals(Af), -7.0, atol=1e-3)


def test_kernels_match_exact_stepping():
    A_s = np.array([[-4.0, 1.0], [0.0, -6.0]])
    est = DisturbanceEstimator(A_s, 0.01, filter_bandwidth=10.0, filter_order=2)
    h = 0.002
    pe = est.pack(h)
    lay = est.state_layout()
    cs = np.array([0.1, -0.2, 0.3, 0.4, 0.0, 0.1, 0.2, -0.1])
    x = np.array([0.05, 0.02])
    model = np.array([1.0, -0.5])
    out = cs.copy()
    estimator_sample(x, pe, out)
    assert np.allclose(out[lay["d_hat"][0]], est.estimate(cs[:2] - x))
    before = out.copy()
    estimator_advance(x, model, pe, out, np.zeros(4))
    d_hat = before[2:4]
    Af, bf = est.filter_matrices()

    def rhs(s, y):
        xh, eta = y[:2], y[2:].reshape(2, 2)
        return np.concatenate(
            [model + d_hat + A_s @ (xh - x), (eta @ Af.T + np.outer(d_hat, bf)).ravel()]
        )

    sol = scipy.integrate.solve_ivp(
        rhs, (0, h), np.concatenate([before[:2], before[4:]]), rtol=1e-12, atol=1e-14
    )
    assert np.allclose(out[:2], sol.y[:2, -1], atol=1e-12)
    assert np.allclose(out[4:], sol.y[2:, -1], atol=1e-10)
    assert np.allclose(out[2:4], d_hat)


def test_bad_estimator_inputs():
    with pytest.raises(ValidationError, match="Hurwitz"):
        DisturbanceEstimator(np.eye(2), 0.01)
    with pytest.raises(ValidationError):
        DisturbanceEstimator(-np.eye(2), 0.0)
    with pytest.raises(ValidationError):
        DisturbanceEstimator(-np.eye(2), 0.01, filter_bandwidth=-1.0)
    with pytest.raises(ValidationError, match="integer multiple"):
        DisturbanceEstimator(-np.eye(2), 0.01).pack(0.003)


def test_filter_order_must_cover_the_needed_derivatives(two):
    e, _, table = two
    low = DisturbanceEstimator(-10.0 * np.eye(2), 0.01, filter_order=1)
    with pytest.raises(ValidationError, match="filter_order"):
        simulate_reference(e.plant, table, e.x0, (0.0, 0.1), estimator=low)
    with pytest.raises(ValidationError, match="estimator"):
        simulate_reference(e.plant, table, e.x0, (0.0, 0.1))
