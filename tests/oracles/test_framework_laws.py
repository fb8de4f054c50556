"""The framework loop against an independent computation of its laws at recorded times.

One run of the chapter-5 framework (consensus on a fixed graph, heterogeneous
non-affine agents starting away from their ideal agents) is recorded at every
step; from the recorded ``q``, ``v``, ``q^id``, ``p^id`` the test recomputes in
NumPy

* the ideal acceleration ``u^c = -L q^id - gamma L p^id`` (Ren & Atkins 2007);
* the tracking reference ``y* = p^id + K_q (q^id - q)`` and its derivative
  ``y*' = u^c + K_q (p^id - v)`` (the framework's reference, chapter 5);
* the trackers' control: the nominal baseline
  ``u = B_nom^-1 (y*' + A_m (v - y*) - A_nom v)``, and the chapter-2 L1 output
  feedback (2.3.1)-(2.3.4) with ``k_g r = y*' - A_m y*``, written here for the
  scalar channels of ``A_m = a_m I``, ``W = w I``, ``B_m = b I``: predictor
  ``yhat' = a_m yhat + b u + sigma``, adaptive law
  ``sigma(i T_s) = -a_m e^(a_m T_s) / (e^(a_m T_s) - 1) (yhat - y)(i T_s)``,
  filter ``eta' = k w (eta - sigma)``, ``u = (k_g r - eta) / b``, each advanced
  exactly over the step ``h`` with its input held;
* the MRAC tracker (affine agents): reference model ``v_m' = a_m v_m + y*' - a_m y*``
  stepped exactly, ``u = k_x v + k_r rbar - theta^T phi`` with
  ``rbar = (y*' - a_m y*) / b_nom``, ``phi = (v |v|, sin q cos v, 1, v)``, and the laws
  ``k_x' = -gamma v e``, ``k_r' = -gamma rbar e``, ``theta' = gamma phi e``
  (``e = v - v_m``) by one Euler step per ``h`` (Ioannou & Sun 1996, sec. 6.3).
"""

import math

import numpy as np

from l1coord.cooperative import Consensus
from l1coord.framework import (
    Framework,
    L1Tracker,
    MRACTracker,
    NominalTracker,
    simulate_framework,
)
from l1coord.graphs import cycle
from l1coord.models.agents import (
    InternalDynamicsAgent,
    NonAffineAgent,
    VaryingGainAgent,
    heterogeneous,
)

N, GAMMA, K_Q = 5, 1.5, 2.3


def _framework(tracker, affine=False):
    rng = np.random.default_rng(21)
    q0, p0 = rng.normal(size=(N, 2)) * 3.0, rng.normal(size=(N, 2))
    if affine:
        a = heterogeneous(VaryingGainAgent(), N, seed=23)
        b = heterogeneous(InternalDynamicsAgent(), N, seed=24)
        agents = [a[i] if i % 2 == 0 else b[i] for i in range(N)]
    else:
        agents = heterogeneous(NonAffineAgent(), N, seed=22)
    x0 = np.column_stack(
        [q0 + rng.uniform(-1, 1, (N, 2)), p0 + rng.uniform(-1, 1, (N, 2)), np.zeros((N, 2))]
    )
    return Framework(
        law=Consensus(gamma=GAMMA),
        topology=cycle(N),
        agents=agents,
        tracker=tracker,
        q0=q0,
        p0=p0,
        x0=x0,
        K_q=K_Q,
    )


def _ideal_accel(q, p):
    L = cycle(N).laplacian()
    return -np.einsum("ij,tjd->tid", L, q + GAMMA * p)


def _check_reference(res):
    assert res.ok
    q_id, p_id, q, v = res.q_ideal, res.p_ideal, res.q, res.v
    # the agents really are away from their ideal agents, so K_q matters
    assert np.abs(q_id - q).max() > 0.3
    np.testing.assert_allclose(res.y_star, p_id + K_Q * (q_id - q), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(
        res.y_star_dot, _ideal_accel(q_id, p_id) + K_Q * (p_id - v), rtol=1e-12, atol=1e-12
    )
    # and the oracle is sharp: a gain 5 % off is far outside the tolerance
    assert np.abs(res.y_star - (p_id + 0.95 * K_Q * (q_id - q))).max() > 1e-2


def test_reference_and_nominal_law_equal_their_formulas():
    tracker = NominalTracker(a_m=-8.0)
    fw = _framework(tracker)
    res = simulate_framework(fw, t_final=0.5, h=1e-3, record_every=1)
    _check_reference(res)
    v, ys, ysd = res.v, res.y_star, res.y_star_dot
    for i, agent in enumerate(fw.agents):
        A_nom, B_nom = agent.nominal_model()
        target = ysd[:, i] + (v[:, i] - ys[:, i]) @ (-8.0 * np.eye(2)).T - v[:, i] @ A_nom.T
        np.testing.assert_allclose(
            res.u[:, i], target @ np.linalg.inv(B_nom).T, rtol=1e-12, atol=1e-12
        )


def test_reference_and_l1_output_feedback_equal_their_formulas():
    a_m, k, w, T_s, h = -10.0, 100.0, -1.0, 5e-3, 1e-3
    fw = _framework(L1Tracker(a_m=a_m, k=k, T_s=T_s, w=w))
    res = simulate_framework(fw, t_final=0.5, h=h, record_every=1)
    _check_reference(res)
    n_s = round(T_s / h)
    ea, ef = math.exp(a_m * h), math.exp(k * w * h)
    ks = -a_m * math.exp(a_m * T_s) / (math.exp(a_m * T_s) - 1.0)
    v, ys, ysd = res.v, res.y_star, res.y_star_dot
    for i, agent in enumerate(fw.agents):
        b = agent.nominal_model()[1][0, 0]
        yhat = v[0, i].copy()
        y_des = v[0, i].copy()
        sigma = np.zeros(2)
        eta = np.zeros(2)
        for s in range(res.time.size):
            if s % n_s == 0:
                sigma = ks * (yhat - v[s, i])
            kgr = ysd[s, i] - a_m * ys[s, i]
            u = (kgr - eta) / b
            np.testing.assert_allclose(res.signals["yhat"][s, i], yhat, rtol=1e-11, atol=1e-11)
            np.testing.assert_allclose(res.signals["sigma_hat"][s, i], sigma, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(res.signals["y_des"][s, i], y_des, rtol=1e-11, atol=1e-11)
            np.testing.assert_allclose(res.u[s, i], u, rtol=1e-10, atol=1e-10)
            yhat = ea * yhat + (ea - 1.0) / a_m * (b * u + sigma)
            y_des = ea * y_des + (ea - 1.0) / a_m * kgr
            eta = ef * eta - (ef - 1.0) * sigma
    # the adaptation is active (the oracle checks a non-trivial sigma)
    assert np.abs(res.signals["sigma_hat"]).max() > 0.1


def test_reference_and_mrac_law_equal_their_formulas():
    a_m, gamma, h = -8.0, 6.0, 1e-3
    fw = _framework(MRACTracker(a_m=a_m, gamma=gamma), affine=True)
    res = simulate_framework(fw, t_final=0.5, h=h, record_every=1)
    _check_reference(res)
    q, v, ys, ysd = res.q, res.v, res.y_star, res.y_star_dot
    ea = math.exp(a_m * h)
    for i, agent in enumerate(fw.agents):
        A_nom, B_nom = agent.nominal_model()
        b, a_nom = B_nom[0, 0], A_nom[0, 0]
        v_m = v[0, i].copy()
        k_x = np.full(2, (a_m - a_nom) / b)
        k_r = np.ones(2)
        theta = np.zeros((2, 4))
        for s in range(res.time.size):
            vv, qq = v[s, i], q[s, i]
            phi = np.stack([vv * np.abs(vv), np.sin(qq) * np.cos(vv), np.ones(2), vv], axis=1)
            rbar = (ysd[s, i] - a_m * ys[s, i]) / b
            u_ad = -np.sum(theta * phi, axis=1)
            np.testing.assert_allclose(res.signals["v_model"][s, i], v_m, rtol=1e-11, atol=1e-11)
            np.testing.assert_allclose(res.signals["k_x"][s, i], k_x, rtol=1e-11, atol=1e-11)
            np.testing.assert_allclose(res.signals["k_r"][s, i], k_r, rtol=1e-11, atol=1e-11)
            np.testing.assert_allclose(res.signals["u_ad"][s, i], u_ad, rtol=1e-10, atol=1e-11)
            np.testing.assert_allclose(
                res.u[s, i], k_x * vv + k_r * rbar + u_ad, rtol=1e-10, atol=1e-11
            )
            e = vv - v_m
            k_x = k_x - h * gamma * vv * e
            k_r = k_r - h * gamma * rbar * e
            theta = theta + h * gamma * phi * e[:, None]
            v_m = ea * v_m + (ea - 1.0) / a_m * (ysd[s, i] - a_m * ys[s, i])
    # the laws adapted: the gains moved from their initial values
    assert np.abs(res.signals["k_r"][-1] - 1.0).max() > 1e-3
