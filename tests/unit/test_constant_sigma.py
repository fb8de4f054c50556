"""The piecewise-constant law's identity for a constant sigma (eq. 2.3.2).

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
    res = simulate(
        plant, ctrl, Sinusoid(size=2, frequency=3.0), t_final=40 * T_s, h=h, method="exact"
    )
    samples = np.arange(0, res.time.size, steps_per_sample)
    ytilde = res["yhat"][samples] - res["y"][samples]
    sigma_hat = res["sigma_hat"][samples]
    scale = np.max(np.abs(sigma))
    np.testing.assert_allclose(ytilde[0], 0.0, atol=1e-15)  # yhat(0) = y(0)
    np.testing.assert_allclose(
        ytilde[1:], np.tile(-phi(A_m, T_s) @ sigma, (samples.size - 1, 1)), atol=1e-12 * scale
    )
    np.testing.assert_allclose(
        sigma_hat[1:],
        np.tile(scipy.linalg.expm(A_m * T_s) @ sigma, (samples.size - 1, 1)),
        rtol=1e-9,
        atol=1e-12,
    )
    # sigma_hat is held between samples
    if steps_per_sample > 1:
        np.testing.assert_array_equal(res["sigma_hat"][samples[2] + 1], sigma_hat[2])


@pytest.mark.parametrize("reference_input", ["r", "trajectory"])
def test_diagonal_structure_skips_only_structural_zeros(reference_input):
    """The kernels' diagonal path (dg = 1) equals the full matrix path on a diagonal design."""
    from l1coord.l1.output_feedback import LAYOUT, of_advance, of_control, of_init, of_sample

    ctrl = L1OutputFeedback(
        A_m=np.diag([-100.0, -40.0]),
        B_m=np.diag([1.0, 5.0]),
        W=-np.eye(2),
        k=80.0,
        T_s=1e-4,
        reference_input=reference_input,
    )
    pc = ctrl.pack(1e-4)
    diag = ctrl.layout()
    assert diag.sizes["dg"] == 1
    general = LAYOUT.bind({**diag.sizes, "dg": 0})
    outs = []
    for lay in (diag, general):
        init, sample, control, advance = (
            lay.specialised(f) for f in (of_init, of_sample, of_control, of_advance)
        )
        rng = np.random.default_rng(0)
        cs = np.zeros(ctrl.n_state)
        y, u = rng.normal(size=2), np.zeros(2)
        init(0.0, y, np.zeros(ctrl.n_ref), pc, cs)
        for _ in range(5):
            y, ref = rng.normal(size=2), rng.normal(size=ctrl.n_ref)
            sample(0.0, y, ref, pc, cs)
            control(0.0, y, ref, pc, cs, u)
            advance(0.0, y, ref, u, pc, cs)
        outs.append((cs[: 4 * 2 + 2].copy(), u.copy()))
    np.testing.assert_array_equal(outs[0][0], outs[1][0])
    np.testing.assert_array_equal(outs[0][1], outs[1][1])
    # a non-diagonal design takes the full path
    full = L1OutputFeedback(
        A_m=[[-3.0, 1.0], [0.0, -4.0]], B_m=np.eye(2), W=-np.eye(2), k=10.0, T_s=1e-3
    )
    assert full.layout().sizes["dg"] == 0
