"""With no uncertainty (the plant is the predictor's model) L1 reproduces the desired system."""

import numpy as np
import pytest
import scipy.linalg

from l1coord.l1 import L1OutputFeedback
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate


@pytest.mark.parametrize("method,tol", [("exact", 1e-12), ("rk4", 1e-9)])
def test_plant_equal_to_model_follows_desired_system(method, tol):
    A_m = np.array([[-5.0, 1.0], [0.0, -8.0]])
    B_m = np.diag([1.0, 5.0])
    ctrl = L1OutputFeedback(A_m=A_m, B_m=B_m, W=-np.eye(2), k=50.0, T_s=1e-3)
    plant = LinearPlant(A_m, B_m)
    ref = Sinusoid(size=2, frequency=(1.0, 2.0), kind="cosine")
    res = simulate(plant, ctrl, ref, t_final=3.0, h=1e-3, method=method)
    np.testing.assert_allclose(res["y"], res["y_des"], atol=tol)
    np.testing.assert_allclose(res["sigma_hat"], 0.0, atol=tol * 1e3)
    # and y_des is the exact ZOH response of (2.2.5) to the held reference (k_g = -A_m)
    Ad = scipy.linalg.expm(A_m * 1e-3)
    Ph = np.linalg.solve(A_m, Ad - np.eye(2))
    yd = np.zeros(2)
    r = res["r"]
    for i in range(200):
        yd = Ad @ yd + Ph @ (-A_m @ r[i])
    np.testing.assert_allclose(res["y_des"][200], yd, atol=1e-12)
