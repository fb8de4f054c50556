"""Projection-based L1 state feedback (Cao and Hovakimyan, IEEE TAC 53(2), 2008) against
its equations.

From the recorded state ``x`` and reference ``r``, the test steps the controller
itself, with the projection operator of Pomet and Praly (1992) in the form of
Lavretsky and Wise (2013) written here from its definition
(``f(theta) = ((eps + 1) |theta|^2 - theta_max^2) / (eps theta_max^2)``;
``Proj(theta, y) = y - grad f grad f^T y f / |grad f|^2`` when ``f > 0`` and
``y^T grad f > 0``, else ``y``), ``P`` from ``A_m^T P + P A_m = -I`` solved here
as a linear system, the laws ``theta' = G Proj(theta, -x xtilde^T P b)``,
``sigma' = G Proj(sigma, -xtilde^T P b)``, ``omega' = G Proj(omega - omega_c, -u xtilde^T P b)``
by forward Euler, and the predictor, desired system and filter
(``D = 1/s`` closed at ``omega_c``: ``xi' = -omega_c k xi + (omega - omega_c) u +
theta^T x + sigma - k_g r``, ``u = -k xi``) advanced exactly with inputs held.
"""

import numpy as np
import scipy.linalg

from l1coord.l1 import L1ProjectionStateFeedback, ProjectionBound
from l1coord.models import LinearPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate


def proj(theta, y, theta_max, eps):
    f = ((eps + 1.0) * theta @ theta - theta_max**2) / (eps * theta_max**2)
    grad = 2.0 * (eps + 1.0) / (eps * theta_max**2) * theta
    if f > 0 and y @ grad > 0:
        return y - grad * (grad @ y) * f / (grad @ grad), True
    return y, False


def test_projection_state_feedback_follows_its_equations():
    A_m = np.array([[0.0, 1.0], [-25.0, -10.0]])
    b = np.array([0.0, 1.0])
    c = np.array([1.0, 0.0])
    k, G, h = 60.0, 2e3, 1e-4
    tb, sb, lo, hi, weps = ProjectionBound(0.03, 0.2), ProjectionBound(0.5, 0.3), 0.5, 1.5, 0.1
    ctrl = L1ProjectionStateFeedback(
        A_m=A_m,
        b=b,
        c=c,
        k=k,
        Gamma=G,
        theta_bound=tb,
        sigma_bound=sb,
        omega_range=(lo, hi),
        omega_epsilon=weps,
        T_s=h,
    )
    # true theta far outside the bound: the projection must act
    plant = LinearPlant(A_m + np.outer(b, [-20.0, 4.0]), 1.2 * b[:, None], c=0.8 * b, x0=[0.1, 0.0])
    res = simulate(plant, ctrl, Sinusoid(size=1, frequency=2.0), t_final=0.3, h=h, method="exact")
    x, r = res["x"], res["r"][:, 0]
    n = 2
    # A^T P + P A = -I as (I kron A^T + A^T kron I) vec(P) = -vec(I)
    M = np.kron(np.eye(n), A_m.T) + np.kron(A_m.T, np.eye(n))
    P = np.linalg.solve(M, -np.eye(n).ravel()).reshape(n, n)
    Pb = P @ b
    Ad = scipy.linalg.expm(A_m * h)
    gb = np.linalg.solve(A_m, Ad - np.eye(n)) @ b
    k_g = -1.0 / (c @ np.linalg.solve(A_m, b))
    w_c = 0.5 * (lo + hi)
    ef = np.exp(-w_c * k * h)
    xhat, x_des = x[0].copy(), x[0].copy()
    theta, sigma, omega, xi = np.zeros(n), 0.0, w_c, 0.0
    active = np.zeros(3, int)
    for s in range(res.time.size):
        u = -k * xi
        np.testing.assert_allclose(res["xhat"][s], xhat, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(res["theta_hat"][s], theta, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["sigma_hat"][s, 0], sigma, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["omega_hat"][s, 0], omega, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["u"][s, 0], u, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res["y_des"][s, 0], c @ x_des, rtol=1e-10, atol=1e-12)
        sv = (xhat - x[s]) @ Pb
        eta = omega * u + theta @ x[s] + sigma
        v = (omega - w_c) * u + theta @ x[s] + sigma - k_g * r[s]
        xhat = Ad @ xhat + gb * eta
        x_des = Ad @ x_des + gb * k_g * r[s]
        xi = ef * xi + (1.0 - ef) / (w_c * k) * v
        d_th, a1 = proj(theta, -x[s] * sv, tb.theta_max, tb.epsilon)
        d_si, a2 = proj(np.array([sigma]), np.array([-sv]), sb.theta_max, sb.epsilon)
        d_om, a3 = proj(np.array([omega - w_c]), np.array([-u * sv]), 0.5 * (hi - lo), weps)
        active += [a1, a2, a3]
        theta = theta + h * G * d_th
        sigma = sigma + h * G * d_si[0]
        omega = omega + h * G * d_om[0]
    # the projection of theta acted at many steps, and kept theta in its ball
    assert active[0] > 100
    assert np.linalg.norm(res["theta_hat"], axis=1).max() <= tb.theta_max * (1 + 1e-9)
