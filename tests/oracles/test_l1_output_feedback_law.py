"""Chapter-2 L1 output feedback (eqs. 2.3.1-2.3.4) against its equations, full matrices.

From the recorded output ``y`` and reference ``r`` of a closed-loop run with a
design whose matrices are all full (the kernels' general path), the test steps
the controller itself, each matrix computed here from its definition
(``e^(A h)``, ``Gamma(h) = A^-1 (e^(A h) - I)``):

* predictor ``yhat' = A_m yhat + B_m u + sigma``, ``yhat(0) = y(0)``;
* law ``sigma = -Gamma(T_s)^-1 e^(A_m T_s) (yhat - y)(i T_s)``, held over ``[i T_s, (i+1) T_s)``;
* filter ``C(s) = -(sI - kW)^-1 kW``: ``eta' = kW (eta - sigma)``;
* control ``u = B_m^-1 (k_g r - eta)``, ``u_ad = -B_m^-1 eta``, ``k_g = -A_m``;
* desired system ``y_des' = A_m y_des + k_g r``;

each advanced exactly over a step with its inputs held, and compares every
recorded signal at every step.
"""

import numpy as np
import pytest
import scipy.linalg

from l1coord.l1 import L1OutputFeedback
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate


def _gamma(A, h):
    return np.linalg.solve(A, scipy.linalg.expm(A * h) - np.eye(A.shape[0]))


@pytest.mark.parametrize("steps_per_sample", [1, 3])
def test_output_feedback_signals_follow_the_equations(steps_per_sample):
    h = 1e-3
    T_s = steps_per_sample * h
    A_m = np.array([[-3.0, 2.0], [-1.0, -4.0]])
    B_m = np.array([[2.0, 0.5], [-0.3, 1.0]])
    W = np.array([[-1.0, 0.3], [0.2, -1.5]])
    k = 20.0
    ctrl = L1OutputFeedback(A_m=A_m, B_m=B_m, W=W, k=k, T_s=T_s)
    assert ctrl.layout().sizes["dg"] == 0  # the general (non-diagonal) path of the kernels
    plant = LinearPlant(
        A_m + np.array([[0.5, -0.4], [0.3, 0.6]]), 1.4 * B_m, c=[0.4, -0.7], x0=[0.2, -0.1]
    )
    res = simulate(
        plant, ctrl, Sinusoid(size=2, frequency=(3.0, 1.0)), t_final=0.3, h=h, method="exact"
    )
    y, r = res["y"], res["r"]
    Ad, Gh = scipy.linalg.expm(A_m * h), _gamma(A_m, h)
    Ks = -np.linalg.solve(_gamma(A_m, T_s), scipy.linalg.expm(A_m * T_s))
    Ef = scipy.linalg.expm(k * W * h)
    k_g = -A_m
    Bi = np.linalg.inv(B_m)
    yhat, y_des = y[0].copy(), y[0].copy()
    sig, eta = np.zeros(2), np.zeros(2)
    for s in range(res.time.size):
        if s % steps_per_sample == 0:
            sig = Ks @ (yhat - y[s])
        u = Bi @ (k_g @ r[s] - eta)
        np.testing.assert_allclose(res["yhat"][s], yhat, rtol=0, atol=1e-11)
        np.testing.assert_allclose(res["sigma_hat"][s], sig, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["eta"][s], eta, rtol=0, atol=1e-10)
        np.testing.assert_allclose(res["u_ad"][s], -Bi @ eta, rtol=0, atol=1e-10)
        np.testing.assert_allclose(res["u"][s], u, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(res["y_des"][s], y_des, rtol=0, atol=1e-11)
        yhat = Ad @ yhat + Gh @ (B_m @ u + sig)
        y_des = Ad @ y_des + Gh @ (k_g @ r[s])
        eta = Ef @ eta - (Ef - np.eye(2)) @ sig
    assert np.abs(res["sigma_hat"]).max() > 0.1 and np.abs(res["eta"]).max() > 0.1
