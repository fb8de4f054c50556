"""Baselines against closed forms and L1: zero uncertainty, and MRAC's Lyapunov argument."""

import numpy as np
import pytest

from l1coord.filters import LowPassFilter
from l1coord.l1 import L1StateFeedback, MRACController, nominal_state_feedback
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate

A_M = np.array([[0.0, 1.0], [-25.0, -10.0]])
B_M = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])


def affine_regressor(t, x, p, out):
    out[0] = x[0]
    out[1] = x[1]
    out[2] = 1.0


@pytest.mark.parametrize("method,tol", [("exact", 1e-10), ("rk4", 1e-9)])
def test_l1_with_zero_uncertainty_equals_nominal_loop(method, tol):
    # plant = predictor model (omega = omega_0, no f1, f2): sigma_hat = 0 and u = C(s) K_g r /
    # omega_0, which is the nominal design with the L1 filter as reference prefilter
    l1 = L1StateFeedback(
        A_m=A_M, B_m=B_M, C=C, K=50.0, T_s=1e-3, omega_0=1.5, omega_range=(0.5, 2.0)
    )
    nom = nominal_state_feedback(
        A_M, B_M, C, omega_0=1.5, prefilter=LowPassFilter(l1.filter_system())
    )
    plant = LinearPlant(A_M, 1.5 * B_M, x0=[0.2, -0.1])
    ref = Sinusoid(size=1, frequency=2.0)
    a = simulate(plant, l1, ref, t_final=2.0, h=1e-3, method=method)
    b = simulate(plant, nom, ref, t_final=2.0, h=1e-3, method=method)
    np.testing.assert_allclose(a["sigma1_hat"], 0.0, atol=1e-9)
    np.testing.assert_allclose(a["u"], b["u"], atol=tol * 1e3)
    np.testing.assert_allclose(a["x"], b["x"], atol=tol)
    np.testing.assert_allclose(a["y_des"], b["y_des"], atol=1e-13)


def test_mrac_with_zero_uncertainty_is_its_reference_model():
    mr = MRACController(A_m=A_M, B=B_M, C=C, phi=affine_regressor, n_phi=3, Gamma=50.0)
    plant = LinearPlant(A_M, B_M, x0=[0.3, 0.0])
    res = simulate(plant, mr, Sinusoid(size=1), t_final=3.0, h=1e-3, method="exact")
    np.testing.assert_allclose(res["x"], res["x_des"], atol=1e-13)
    np.testing.assert_allclose(res["theta_hat"], 0.0, atol=1e-14)
    np.testing.assert_allclose(res["K_r_hat"][:, 0], mr.K_g[0, 0], rtol=1e-14)


def test_mrac_constant_theta_error_vanishes_and_lyapunov_decreases():
    # x' = A_m x + b lam (u + theta^T [x1, x2, 1]): affine, stepped exactly
    lam, theta = 1.5, np.array([-3.0, 2.0, 0.5])
    b = B_M[:, 0]
    A = A_M + lam * np.outer(b, theta[:2])
    plant = LinearPlant(A, lam * B_M, c=lam * b * theta[2], x0=[0.0, 0.0])
    mr = MRACController(A_m=A_M, B=B_M, C=C, phi=affine_regressor, n_phi=3, Gamma=200.0, T_s=1e-4)
    ref = Sinusoid(size=1, frequency=(1.0,), amplitude=1.0)
    res = simulate(plant, mr, ref, t_final=30.0, h=1e-4, method="exact", record_every=10)
    e = res["x"] - res["x_des"]
    t = res.time
    # Barbalat: e -> 0 (no rate is guaranteed); the error envelope over successive windows
    # of 5 s falls, and the last is a small fraction of the first
    env = [np.abs(e[(t >= a) & (t < a + 5.0)]).max() for a in (0.0, 10.0, 20.0, 25.0)]
    assert all(b < a for a, b in zip(env, env[1:])), env
    assert env[-1] < 0.1 * env[0]
    th_tilde = res["theta_hat"][:, :, None] - theta[None, :, None]
    kr_tilde = res["K_r_hat"][:, :, None] - mr.K_g[0, 0] / lam
    V = mr.lyapunov_function(e, th_tilde, kr_tilde, [[lam]])
    # V' = -e^T Q e <= 0; the Euler step of the law adds O(h^2) per step
    assert np.max(np.diff(V)) <= 1e-6 * V[0]
    assert V[-1] < V[0]
