"""State-feedback L1 (Xargay, Hovakimyan and Cao 2010): the piecewise-constant law's
constant-sigma identity, the unmatched basis, the filter and minimum-phase checks.

Constant-sigma identity.  Plant = predictor model with a constant stacked sigma,
``x' = A_m x + B_m omega_0 u + B sigma``, ``B = [B_m B_um]``, stepped exactly with the
controller's held input.  The prediction error obeys ``xtilde' = A_m xtilde +
B (sigma_hat - sigma)`` whatever ``u`` is, so over one period
``xtilde((i+1)T) = e^(A T) xtilde(iT) + Phi(T) B (sigma_hat_i - sigma)``; with the law
``B sigma_hat_i = -Phi^-1 e^(A T) xtilde(iT)`` this is ``xtilde((i+1)T) = -Phi B sigma``
for every ``i >= 0``, hence ``sigma_hat_i = B^-1 Phi^-1 e^(A T) Phi B sigma =
B^-1 e^(A T) B sigma`` (``Phi`` and ``e^(A T)`` commute) from the second sample on.
"""

import numpy as np
import pytest
import scipy.linalg

from l1coord.errors import ValidationError
from l1coord.l1 import (
    L1StateFeedback,
    check_filter_requirements,
    phi,
    transmission_zeros,
    unmatched_basis,
)
from l1coord.lti import StateSpace, TransferFunction
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate

A3 = np.array([[-2.0, 1.0, 0.5], [0.3, -3.0, 1.0], [-1.0, 0.4, -4.0]])
B3 = np.array([[0.2], [1.0], [-0.5]])
C3 = np.array([[1.0, 0.5, 0.0]])


@pytest.mark.parametrize("steps_per_sample", [1, 4])
@pytest.mark.parametrize("unmatched", ["dynamic", "none"])
def test_constant_sigma_identity(steps_per_sample, unmatched):
    h = 1e-3
    T_s = steps_per_sample * h
    ctrl = L1StateFeedback(
        A_m=A3,
        B_m=B3,
        C=C3,
        K=30.0,
        T_s=T_s,
        omega_0=1.5,
        omega_range=(1.0, 2.0),
        unmatched=unmatched,
    )
    sigma = np.array([0.7, -1.3, 0.4])
    plant = LinearPlant(A3, 1.5 * B3, c=ctrl.B @ sigma, x0=[0.2, -0.1, 0.3])
    res = simulate(
        plant, ctrl, Sinusoid(size=1, frequency=3.0), t_final=40 * T_s, h=h, method="exact"
    )
    s = np.arange(0, res.time.size, steps_per_sample)
    xt = res["xhat"][s] - res["x"][s]
    est = np.hstack([res["sigma1_hat"], res["sigma2_hat"]])[s]
    np.testing.assert_allclose(xt[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(
        xt[1:], np.tile(-phi(A3, T_s) @ ctrl.B @ sigma, (s.size - 1, 1)), atol=1e-12
    )
    want = np.linalg.solve(ctrl.B, scipy.linalg.expm(A3 * T_s) @ ctrl.B @ sigma)
    np.testing.assert_allclose(est[1:], np.tile(want, (s.size - 1, 1)), rtol=1e-8, atol=1e-10)
    if steps_per_sample > 1:  # held between samples
        np.testing.assert_array_equal(res["sigma1_hat"][s[2] + 1], res["sigma1_hat"][s[2]])


def test_unmatched_basis_is_orthonormal_null_space():
    B_m = np.array([[1.0, 0.0], [2.0, 1.0], [0.0, 3.0], [1.0, 1.0]])
    B_um = unmatched_basis(B_m)
    assert B_um.shape == (4, 2)
    np.testing.assert_allclose(B_m.T @ B_um, 0.0, atol=1e-14)
    np.testing.assert_allclose(B_um.T @ B_um, np.eye(2), atol=1e-14)
    ctrl = L1StateFeedback(A_m=A3, B_m=B3, C=C3, K=10.0, T_s=1e-3, unmatched="none")
    np.testing.assert_allclose(B3.T @ ctrl.B_um, 0.0, atol=1e-14)
    assert np.linalg.matrix_rank(ctrl.B) == 3


def test_transmission_zeros_of_a_known_system():
    # H(s) = (s - 2) / ((s + 1)(s + 3)): a zero at +2
    ss = TransferFunction([1.0, -2.0], [1.0, 4.0, 3.0]).to_state_space()
    np.testing.assert_allclose(transmission_zeros(ss.A, ss.B, ss.C), [2.0], rtol=1e-10)


def test_dynamic_compensator_matches_its_transfer_function():
    # G_2(s) = F(s) H_m^-1(s) H_um(s) with F = K D (I + omega_0 K D)^-1, on a frequency grid
    ctrl = L1StateFeedback(
        A_m=A3, B_m=B3, C=C3, K=30.0, T_s=1e-3, omega_0=1.5, omega_range=(1.0, 2.0)
    )
    assert np.all(ctrl.zeros.real < 0)
    w = np.logspace(-2, 3, 25)
    Hm = StateSpace(A3, B3, C3).frequency_response(w)
    Hu = StateSpace(A3, ctrl.B_um, C3).frequency_response(w)
    F = 30.0 / (1j * w + 1.5 * 30.0)
    want = F[:, None, None] * np.linalg.solve(Hm, Hu)
    got = ctrl.compensator.frequency_response(w)
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9)


def test_filter_check_on_grid_and_its_refusals():
    chk = check_filter_requirements(
        10.0, StateSpace([[0.0]], [[1.0]], [[1.0]]), (0.5, 2.0), n_grid=11
    )
    assert chk.satisfied and chk.omegas[0] == 0.5 and chk.omegas[-1] == 2.0
    assert len(chk.omegas) == 11 and chk.max_pole_real == pytest.approx(-5.0)
    # D(s) = (1 - s) / (s (s + 1)): closed loop s^2 + (1 - omega K) s + omega K
    D_nmp = TransferFunction([-1.0, 1.0], [1.0, 1.0, 0.0]).to_state_space()
    check_filter_requirements(0.5, D_nmp, (0.5, 1.5))
    with pytest.raises(ValidationError, match="omega = "):
        check_filter_requirements(0.5, D_nmp, (0.5, 4.0))
    with pytest.raises(ValidationError, match="C\\(0\\) = I"):  # no integrator
        check_filter_requirements(10.0, StateSpace([[-1.0]], [[1.0]], [[1.0]]), (1.0, 1.0))
    with pytest.raises(ValidationError, match="strictly proper"):
        check_filter_requirements(10.0, StateSpace([[0.0]], [[1.0]], [[1.0]], [[1.0]]), (1.0, 1.0))
    with pytest.raises(ValidationError, match="stable"):
        L1StateFeedback(A_m=A3, B_m=B3, C=C3, K=[[-1.0]], T_s=1e-3)


def test_projection_law_zero_uncertainty_and_bounded_estimates():
    from l1coord.l1 import L1ProjectionStateFeedback, ProjectionBound

    A_m = np.array([[0.0, 1.0], [-25.0, -10.0]])
    b = np.array([0.0, 1.0])
    ctrl = L1ProjectionStateFeedback(
        A_m=A_m,
        b=b,
        c=[1.0, 0.0],
        k=60.0,
        Gamma=1e4,
        theta_bound=ProjectionBound(40.0),
        sigma_bound=ProjectionBound(5.0),
        omega_range=(0.5, 1.5),
        T_s=1e-4,
    )
    ref = Sinusoid(size=1)
    # plant = predictor model at omega_hat(0) = omega_c = 1: xtilde = 0, estimates unchanged
    res = simulate(LinearPlant(A_m, b[:, None]), ctrl, ref, t_final=1.0, h=1e-4, method="exact")
    np.testing.assert_allclose(res["xhat"], res["x"], atol=1e-12)
    np.testing.assert_allclose(res["theta_hat"], 0.0, atol=1e-9)
    np.testing.assert_allclose(res["omega_hat"], 1.0, atol=1e-12)
    # matched constant theta and sigma: estimates stay in their projection balls and the
    # prediction error stays small
    theta = np.array([-20.0, 4.0])
    plant = LinearPlant(A_m + np.outer(b, theta), 1.2 * b[:, None], c=0.8 * b, x0=[0.1, 0.0])
    res = simulate(plant, ctrl, ref, t_final=5.0, h=1e-4, method="exact", record_every=10)
    assert np.linalg.norm(res["theta_hat"], axis=1).max() <= 40.0 * (1 + 1e-6)
    assert np.all((res["omega_hat"] >= 0.5 - 1e-6) & (res["omega_hat"] <= 1.5 + 1e-6))
    # Cao and Hovakimyan (2008), Lemma 1: ||xtilde||_inf <= sqrt(theta_m / (lambda_min(P) Gamma))
    # with theta_m = 4 theta_max^2 + 4 sigma_max^2 + (omega_hi - omega_lo)^2
    theta_m = 4 * 40.0**2 + 4 * 5.0**2 + (1.5 - 0.5) ** 2
    bound = np.sqrt(theta_m / (np.linalg.eigvalsh(ctrl.P)[0] * 1e4))
    assert np.linalg.norm(res["xhat"] - res["x"], axis=1).max() <= bound
