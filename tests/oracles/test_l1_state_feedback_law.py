"""L1 state feedback (Xargay, Hovakimyan and Cao, ACC 2010) against its equations.

From the recorded plant state ``x`` and reference ``r`` of a closed-loop run, the
test steps the controller's equations itself, with every matrix computed here
from its definition (``e^(A_m h)``, ``Gamma(h) = A_m^-1 (e^(A_m h) - I)``):

* predictor ``xhat' = A_m xhat + B_m (omega_0 u + sigma1) + B_um sigma2``, ``xhat(0) = x(0)``;
* piecewise-constant law ``[sigma1; sigma2] = -B^-1 Gamma(T_s)^-1 e^(A_m T_s) (xhat - x)(i T_s)``;
* control ``u = -K D(s) (omega_0 u + sigma1 + G_0 sigma2 - K_g r)`` with ``D = 1/s``:
  ``xi' = -omega_0 k xi + (sigma1 + G_0 sigma2 - K_g r)``, ``u = -k xi``;
  ``G_0 = H_m(0)^-1 H_um(0)`` for the static compensation, ``0`` without;
* desired system ``x_des' = A_m x_des + B_m K_g r``, ``K_g = -(C A_m^-1 B_m)^-1``;

all advanced exactly over each step with the inputs held, and compares every
recorded signal at every step.
"""

import numpy as np
import pytest
import scipy.linalg

from l1coord.l1 import L1StateFeedback
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate

A3 = np.array([[-2.0, 1.0, 0.5], [0.3, -3.0, 1.0], [-1.0, 0.4, -4.0]])
B3 = np.array([[0.2], [1.0], [-0.5]])
C3 = np.array([[1.0, 0.5, 0.0]])


def _gamma(A, h):
    return np.linalg.solve(A, scipy.linalg.expm(A * h) - np.eye(A.shape[0]))


@pytest.mark.parametrize("unmatched", ["dc", "none"])
def test_state_feedback_signals_follow_the_equations(unmatched):
    h, T_s, k, w0 = 1e-3, 4e-3, 30.0, 1.5
    ctrl = L1StateFeedback(
        A_m=A3, B_m=B3, C=C3, K=k, T_s=T_s, omega_0=w0, omega_range=(1.0, 2.0), unmatched=unmatched
    )
    B_um = ctrl.B_um
    B = np.hstack([B3, B_um])
    # the plant: other dynamics, another input gain, a constant disturbance
    plant = LinearPlant(
        A3 + np.array([[0.4, 0.0, -0.3], [0.0, 0.5, 0.0], [0.2, 0.0, 0.3]]),
        1.8 * B3,
        c=[0.3, -0.2, 0.5],
        x0=[0.2, -0.1, 0.3],
    )
    res = simulate(plant, ctrl, Sinusoid(size=1, frequency=3.0), t_final=0.4, h=h, method="exact")
    x, r = res["x"], res["r"]
    Ad = scipy.linalg.expm(A3 * h)
    Gh = _gamma(A3, h)
    Ks = -np.linalg.solve(B, np.linalg.solve(_gamma(A3, T_s), scipy.linalg.expm(A3 * T_s)))
    Ainv = np.linalg.inv(A3)
    K_g = -np.linalg.inv(C3 @ Ainv @ B3)
    G0 = (
        np.linalg.solve(C3 @ Ainv @ B3, C3 @ Ainv @ B_um) if unmatched == "dc" else np.zeros((1, 2))
    )
    assert unmatched == "none" or np.abs(G0).max() > 0.05  # the compensation is not trivial
    ef = np.exp(-w0 * k * h)
    xhat, x_des = x[0].copy(), x[0].copy()
    sig = np.zeros(3)
    xi = np.zeros(1)
    n_s = round(T_s / h)
    for s in range(res.time.size):
        if s % n_s == 0:
            sig = Ks @ (xhat - x[s])
        u = -k * xi
        np.testing.assert_allclose(res["xhat"][s], xhat, rtol=0, atol=1e-11)
        np.testing.assert_allclose(res["sigma1_hat"][s], sig[:1], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["sigma2_hat"][s], sig[1:], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["u"][s], u, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(res["x_des"][s], x_des, rtol=0, atol=1e-11)
        np.testing.assert_allclose(res["y_des"][s], C3 @ x_des, rtol=0, atol=1e-11)
        v = sig[:1] + G0 @ sig[1:] - K_g @ r[s]
        xhat = Ad @ xhat + Gh @ (B3 @ (w0 * u + sig[:1]) + B_um @ sig[1:])
        x_des = Ad @ x_des + Gh @ B3 @ (K_g @ r[s])
        xi = ef * xi + (1.0 - ef) / (w0 * k) * v
    # the estimates and the control are far from trivial
    assert np.abs(res["sigma2_hat"]).max() > 0.1 and np.abs(res["u"]).max() > 0.1
