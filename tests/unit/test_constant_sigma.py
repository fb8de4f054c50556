"""The piecewise-constant law's identity for a constant sigma (SPEC section 2).

Plant ``y' = A_m y + B_m u + sigma`` stepped exactly with the controller's held
input: ``ytilde(i T_s) = -Phi(T_s) sigma`` and ``sigma_hat = e^(A_m T_s) sigma``
from the second sample on, whatever the control does.
"""

import numpy as np
import pytest
import scipy.linalg

from l1coord.l1 import L1OutputFeedback, phi
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate

CASES = {
    "diagonal": (np.diag([-100.0, -40.0]), np.diag([1.0, 5.0])),
    "non-diagonal": (np.array([[-3.0, 2.0], [-1.0, -4.0]]), np.array([[2.0, 0.5], [-0.3, 1.0]])),
}


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("steps_per_sample", [1, 4])
def test_constant_sigma_identity(name, steps_per_sample):
    A_m, B_m = CASES[name]
    sigma = np.array([0.7, -1.3])
    h = 1e-3
    T_s = steps_per_sample * h
    ctrl = L1OutputFeedback(A_m=A_m, B_m=B_m, W=-np.eye(2), k=20.0, T_s=T_s)
    plant = LinearPlant(A_m, B_m, c=sigma, x0=[0.2, -0.1])
    res = simulate(plant, ctrl, Sinusoid(size=2, frequency=3.0), t_final=40 * T_s, h=h,
                   method="exact")
    samples = np.arange(0, res.time.size, steps_per_sample)
    ytilde = res["yhat"][samples] - res["y"][samples]
    sigma_hat = res["sigma_hat"][samples]
    scale = np.max(np.abs(sigma))
    np.testing.assert_allclose(ytilde[0], 0.0, atol=1e-15)  # yhat(0) = y(0)
    np.testing.assert_allclose(ytilde[1:], np.tile(-phi(A_m, T_s) @ sigma, (samples.size - 1, 1)),
                               atol=1e-12 * scale)
    np.testing.assert_allclose(sigma_hat[1:],
                               np.tile(scipy.linalg.expm(A_m * T_s) @ sigma,
                                       (samples.size - 1, 1)), rtol=1e-9, atol=1e-12)
    # sigma_hat is held between samples
    if steps_per_sample > 1:
        np.testing.assert_array_equal(res["sigma_hat"][samples[2] + 1], sigma_hat[2])
