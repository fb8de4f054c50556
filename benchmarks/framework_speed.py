"""Benchmark: the chapter-5 framework loop against a NumPy and a hand-fused Numba loop.

What it measures
----------------
``ch6-flocking-switching`` at full size: 50 ideal agents under Olfati-Saber's
Algorithm 2 with the proximity graph recomputed at every RK4 stage, 50
heterogeneous uncertain agents (varying-gain and internal-dynamics models),
each with its own chapter-2 L1 tracker, single rate ``h = T_s = 1e-4``, 30 s
(3 * 10^5 steps), recording every 100th step.

* ``l1coord``: :func:`l1coord.framework.simulate_framework` (one compiled loop) with
  the scenario's Verlet list (``neighbour_skin``: the graph found is the same, so is the
  run); compile (or cache load) and simulation times reported separately.  The same run
  with the graph searched from scratch at every evaluation is timed too, and must equal
  it bit for bit.
* ``hand-fused Numba``: the same closed loop written by hand as one Numba
  function for exactly this configuration (all pairs with the distance cutoff
  ``r``, each pair once, scalar channels of the diagonal L1 design, the two
  agent models inlined, no recording): the practical limit of the loop.  Same
  step order and the same floating-point operations as the library, so the two
  agree to rounding (about 1e-15 relative).
* ``numpy``: the same closed loop written with NumPy arrays vectorised over the
  agents (dense all-pairs flocking forces, the L1 trackers' exact ZOH matrices
  taken from :meth:`L1OutputFeedback.pack`, the agents' dynamics written out in
  NumPy), run on a shortened horizon and scaled linearly to 30 s.

Agreement (:func:`agreement`, also run by the test suite on a tiny horizon):
positions and velocities of the ideal and real agents at the end of the short
horizon, relative to their largest magnitude; the NumPy loop to 1e-9 (its
summation order differs), the fused loop to 1e-13.  The script exits with
status 1 when either check fails, or when the runs with and without the Verlet list
differ.

Targets: the 30-s run under 30 s (faster than real time), at least 5x the
NumPy implementation, and at most 1.1x the hand-fused loop.  A multirate
variant (the ideal network stepped at ``H = ideal_every * h``) is timed too, and
so is the same run over an imperfect network (:mod:`l1coord.framework.network`: a
10 ms delay and 10 % Bernoulli loss on every link) against the perfect network in
the same process (target: at most 30 % extra).

Timing: the l1coord loop, the fused loop and the from-scratch loop are timed in turn,
``--repeat`` rounds (default 3), and the best time of each is compared (so is the
network pair); a slow phase of the machine then falls on every loop alike.  The ratio
of each round is printed too.

Run: ``python benchmarks/framework_speed.py [--short 0.2] [--t-final 30] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit

from l1coord import scenarios
from l1coord.cooperative import FlockingAlgorithm2
from l1coord.framework import Framework, simulate_framework
from l1coord.graphs import ProximityTopology
from l1coord.models.agents import InternalDynamicsAgent, VaryingGainAgent
from l1coord.potentials import (
    P_A,
    P_B,
    P_C,
    P_C1,
    P_C2,
    P_D_ALPHA,
    P_EPS,
    P_H_ALPHA,
    P_R_ALPHA,
    FlockingParams,
    _cos_quarter,
)
from l1coord.scenarios.framework_scenarios import _trackers, initial_rng, make_agents
from l1coord.scenarios.network import grid_positions


def build(n: int, skin: float | None = None):
    """The framework of ``ch6-flocking-switching`` (defaults, seed None) with ``n`` agents;
    ``skin`` (times ``r``): the Verlet skin of its proximity topology (default: the
    scenario's ``neighbour_skin``; 0 searches the graph from scratch at every evaluation)."""
    spec = scenarios.make("ch6-flocking-switching", n_agents=n)
    values = spec.sampled_values(None)
    if skin is None:
        skin = values["neighbour_skin"]
    rng = initial_rng(None)
    q0 = grid_positions(n, values["spacing"], values["jitter"], rng)
    p0 = rng.uniform(-values["speed"], values["speed"], q0.shape)
    prm = FlockingParams(c1=values["c1"])
    leader = np.array(
        [
            [values["leader_x"], values["leader_y"]],
            [values["leader_vx"], values["leader_vy"]],
            [0.0, 0.0],
        ]
    )
    agents = make_agents(values, "affine", n, None)
    tracker = _trackers(values, agents)["l1"]
    fw = Framework(
        law=FlockingAlgorithm2(prm),
        topology=ProximityTopology(prm.r, skin=skin * prm.r),
        agents=agents,
        tracker=tracker,
        q0=q0,
        p0=p0,
        K_q=values["K_q"],
        leader=leader,
    )
    return fw


#: Agreement tolerances (relative to the largest magnitude of each quantity).
TOL_NUMPY = 1e-9
TOL_FUSED = 1e-13


# ----------------------------------------------------------------------- NumPy loop
def _flock_accel(t, q, p, prm, leader0):
    eps, apb, amb, c = prm[P_EPS], prm[P_A] + prm[P_B], prm[P_A] - prm[P_B], prm[P_C]
    h, d_alpha, r_alpha = prm[P_H_ALPHA], prm[P_D_ALPHA], prm[P_R_ALPHA]
    dq = q[None, :, :] - q[:, None, :]  # q_j - q_i, (i, j, dim)
    dp = p[None, :, :] - p[:, None, :]
    r2 = np.einsum("ijk,ijk->ij", dq, dq)
    root = np.sqrt(1.0 + eps * r2)
    z = r2 / (root + 1.0)
    x = z / r_alpha
    inside = x < 1.0
    np.fill_diagonal(inside, False)
    cq = np.cos(0.5 * np.pi * (x - h) / (1.0 - h))
    rho = np.where(x < h, 1.0, cq * cq) * inside
    s = z - d_alpha + c
    g = rho * 0.5 * (apb * s / np.sqrt(1.0 + s * s) + amb) / root
    out = np.einsum("ij,ijk->ik", g, dq) + np.einsum("ij,ijk->ik", rho, dp)
    dim = q.shape[1]
    qr = leader0[:dim] + leader0[dim : 2 * dim] * t
    pr = leader0[dim : 2 * dim]
    return out - prm[P_C1] * (q - qr) - prm[P_C2] * (p - pr)


def _agents_f(t, x, u, P, vg):
    """Vectorised dynamics: VaryingGainAgent rows where ``vg``, InternalDynamicsAgent elsewhere."""
    d = 2
    q, v = x[:, :d], x[:, d : 2 * d]
    dx = np.zeros_like(x)
    dx[:, :d] = v
    # varying gain: p = (dim, g0, g1, w, phase, c_d, d0, d1)
    gain = P[:, 1] * (1.0 + P[:, 2] * np.sin(P[:, 3] * t + P[:, 4]))
    fv = (
        gain[:, None] * u
        - P[:, 5, None] * v * np.abs(v)
        + P[:, 6, None] * np.sin(q) * np.cos(v)
        + P[:, 7, None]
    )
    # internal dynamics: p = (dim, a, b, c, e, l), z = x[:, 4:6]
    z = x[:, 2 * d : 3 * d]
    fi = (
        -P[:, 1, None] * v
        + P[:, 2, None] * (1.0 + P[:, 3, None] * np.tanh(z)) * u
        + P[:, 4, None] * z
    )
    fz = -P[:, 5, None] * z + v + 0.2 * np.sin(q)
    dx[:, d : 2 * d] = np.where(vg[:, None], fv, fi)
    dx[:, 2 * d : 3 * d] = np.where(vg[:, None], 0.0, fz)
    return dx


def numpy_run(fw, t_final: float, h: float):
    """The framework closed loop in NumPy, vectorised over agents (the template's step order).

    Returns the final ``(q_ideal, p_ideal, x)`` and the wall time of the loop alone."""
    n, d = fw.n_agents, fw.dim
    ctrls = [fw.tracker.controller_for(a) for a in fw.agents]
    packs = [c.pack(h) for c in ctrls]
    lay = ctrls[0].layout()  # the controller's declared parameter blocks (l1coord.sim.layout)
    if any(c.layout().sizes != lay.sizes for c in ctrls):
        raise RuntimeError("the agents' controllers differ in structure")
    names = ("ad", "ph", "ks", "fa", "fb", "fc", "fd", "bm", "bi", "kg")
    Ad, Ph, Ks, Fa, Fb, Fc, Fd, Bm, Bi, Kg = (
        np.stack([pk[lay.param_slice(k)].reshape(lay.param_shape(k)) for pk in packs])
        for k in names
    )
    m, nf = lay.sizes["m"], lay.sizes["nf"]
    n_sample = round(ctrls[0].T_s / h)
    prm = fw.law.pack()
    lead0 = fw.leader.ravel().copy() if fw.leader.ndim > 1 else fw.leader.copy()
    nx = fw.x0.shape[1]
    P = np.zeros((n, max(a.params.size for a in fw.agents)))
    for i, a in enumerate(fw.agents):
        P[i, : a.params.size] = a.params
    vg = np.array([isinstance(a, VaryingGainAgent) for a in fw.agents])
    X = fw.x0.copy()
    Q, Pv = fw.q0.copy(), fw.p0.copy()
    KQ = fw.K_q
    mv = lambda M, x: np.einsum("nij,nj->ni", M, x)  # noqa: E731
    y = X[:, d : 2 * d]
    yhat = y.copy()
    sig = np.zeros((n, m))
    eta = np.zeros((n, nf))
    n_steps = round(t_final / h)
    t_start = time.perf_counter()
    for k in range(n_steps + 1):
        t = k * h
        uc = _flock_accel(t, Q, Pv, prm, lead0)
        v, q = X[:, d : 2 * d], X[:, :d]
        ref = np.concatenate([Pv + KQ * (Q - q), uc + KQ * (Pv - v)], axis=1)
        if k % n_sample == 0:
            sig = mv(Ks, yhat - v)
        nu = mv(Fc, eta) + mv(Fd, sig)
        u = mv(Bi, mv(Kg, ref) - nu)
        if k == n_steps:
            break
        yhat = mv(Ad, yhat) + mv(Ph, sig + mv(Bm, u))
        eta = mv(Fa, eta) + mv(Fb, sig)
        # ideal network: RK4 with the leader at the stage times
        a1 = uc
        a2 = _flock_accel(t + 0.5 * h, Q + 0.5 * h * Pv, Pv + 0.5 * h * a1, prm, lead0)
        p2 = Pv + 0.5 * h * a1
        a3 = _flock_accel(t + 0.5 * h, Q + 0.5 * h * p2, Pv + 0.5 * h * a2, prm, lead0)
        p3 = Pv + 0.5 * h * a2
        a4 = _flock_accel(t + h, Q + h * p3, Pv + h * a3, prm, lead0)
        p4 = Pv + h * a3
        Q = Q + h / 6.0 * (Pv + 2 * p2 + 2 * p3 + p4)
        Pv = Pv + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        # agents: RK4 with u held
        k1 = _agents_f(t, X, u, P, vg)
        k2 = _agents_f(t + 0.5 * h, X + 0.5 * h * k1, u, P, vg)
        k3 = _agents_f(t + 0.5 * h, X + 0.5 * h * k2, u, P, vg)
        k4 = _agents_f(t + h, X + h * k3, u, P, vg)
        X = X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    seconds = time.perf_counter() - t_start
    assert nx == X.shape[1]
    return Q, Pv, X, seconds


# ----------------------------------------------------------------- hand-fused Numba loop
KIND_VARYING_GAIN, KIND_INTERNAL = 0, 1


@njit(cache=True)
def _fused_accel(t, Q, P, prm, lead0, out):
    """Algorithm 2 on all pairs within ``r`` (each pair once), leader at ``t``."""
    n = Q.shape[0]
    eps, apb, amb, c = prm[P_EPS], prm[P_A] + prm[P_B], prm[P_A] - prm[P_B], prm[P_C]
    hb, d_alpha, inv_ra = prm[P_H_ALPHA], prm[P_D_ALPHA], 1.0 / prm[P_R_ALPHA]
    kb = 0.5 * math.pi / (1.0 - hb)
    r2max = prm[-1]
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
    for i in range(n):
        qi0, qi1, pi0, pi1 = Q[i, 0], Q[i, 1], P[i, 0], P[i, 1]
        for j in range(i + 1, n):
            d0 = Q[j, 0] - qi0
            d1 = Q[j, 1] - qi1
            r2 = d0 * d0 + d1 * d1
            if r2 >= r2max:
                continue
            root = math.sqrt(1.0 + eps * r2)
            z = r2 / (root + 1.0)
            x = z * inv_ra
            if x >= 1.0:
                continue
            rho = 1.0
            if x >= hb:
                cq = _cos_quarter((x - hb) * kb)
                rho = cq * cq
            s = z - d_alpha + c
            g = rho * 0.5 * (apb * s / math.sqrt(1.0 + s * s) + amb) / root
            f0 = g * d0 + rho * (P[j, 0] - pi0)
            f1 = g * d1 + rho * (P[j, 1] - pi1)
            out[i, 0] += f0
            out[i, 1] += f1
            out[j, 0] -= f0
            out[j, 1] -= f1
    c1, c2 = prm[P_C1], prm[P_C2]
    for k in range(2):
        ql = lead0[k] + lead0[2 + k] * t + 0.5 * lead0[4 + k] * t * t
        pl = lead0[2 + k] + lead0[4 + k] * t
        for i in range(n):
            out[i, k] += -c1 * (Q[i, k] - ql) - c2 * (P[i, k] - pl)


@njit(cache=True)
def _fused_agent_f(kind, t, x, u0, u1, pa, dx):
    if kind == KIND_VARYING_GAIN:  # pa = (dim, g0, g1, w, phase, c_d, d0, d1)
        gain = pa[1] * (1.0 + pa[2] * math.sin(pa[3] * t + pa[4]))
        for k in range(2):
            q, v = x[k], x[2 + k]
            uk = u0 if k == 0 else u1
            dx[k] = v
            dx[2 + k] = gain * uk - pa[5] * v * abs(v) + pa[6] * math.sin(q) * math.cos(v) + pa[7]
            dx[4 + k] = 0.0
    else:  # internal dynamics, pa = (dim, a, b, c, e, l)
        for k in range(2):
            q, v, z = x[k], x[2 + k], x[4 + k]
            uk = u0 if k == 0 else u1
            dx[k] = v
            dx[2 + k] = -pa[1] * v + pa[2] * (1.0 + pa[3] * math.tanh(z)) * uk + pa[4] * z
            dx[4 + k] = -pa[5] * z + v + 0.2 * math.sin(q)


@njit(cache=True)
def fused_loop(n_steps, h, n_sample, prm, lead0, KQ, Q, P, X, kind, PA, L1, bound):
    """The closed loop of :func:`numpy_run` by hand; states updated in place.

    ``L1[i, k]`` holds agent ``i``'s scalar channel ``k`` of the diagonal L1 design:
    ``(ad, ph, ks, fa, fb, fc, fd, bm, bi, kg_y, kg_dy)``.  Returns the number of
    steps done (fewer when a real state leaves ``|x| <= bound``).
    """
    n = Q.shape[0]
    UC = np.empty((n, 2))
    A2 = np.empty((n, 2))
    A3 = np.empty((n, 2))
    A4 = np.empty((n, 2))
    QS = np.empty((n, 2))
    PS = np.empty((n, 2))
    VS = np.empty((n, 2))
    U = np.empty((n, 2))
    yhat = np.empty((n, 2))
    sig = np.zeros((n, 2))
    eta = np.zeros((n, 2))
    for i in range(n):
        yhat[i, 0] = X[i, 2]
        yhat[i, 1] = X[i, 3]
    d1 = np.empty(6)
    d2 = np.empty(6)
    d3 = np.empty(6)
    d4 = np.empty(6)
    xt = np.empty(6)
    c_s = 0
    for step in range(n_steps + 1):
        t = step * h
        _fused_accel(t, Q, P, prm, lead0, UC)
        # trackers: reference, sample, control
        for i in range(n):
            for k in range(2):
                v = X[i, 2 + k]
                ys = P[i, k] + KQ * (Q[i, k] - X[i, k])
                dys = UC[i, k] + KQ * (P[i, k] - v)
                c = L1[i, k]
                if c_s == 0:
                    sig[i, k] = c[2] * (yhat[i, k] - v)
                nu = c[5] * eta[i, k] + c[6] * sig[i, k]
                U[i, k] = c[8] * (c[9] * ys + c[10] * dys - nu)
        c_s += 1
        if c_s == n_sample:
            c_s = 0
        if step == n_steps:
            return step
        for i in range(n):
            for k in range(2):
                c = L1[i, k]
                yhat[i, k] = c[0] * yhat[i, k] + c[1] * (sig[i, k] + c[7] * U[i, k])
                eta[i, k] = c[3] * eta[i, k] + c[4] * sig[i, k]
        # ideal network: RK4, velocities accumulated as the library does
        for i in range(n):
            for k in range(2):
                QS[i, k] = Q[i, k] + 0.5 * h * P[i, k]
                PS[i, k] = P[i, k] + 0.5 * h * UC[i, k]
        _fused_accel(t + 0.5 * h, QS, PS, prm, lead0, A2)
        for i in range(n):
            for k in range(2):
                VS[i, k] = PS[i, k]
                QS[i, k] = Q[i, k] + 0.5 * h * PS[i, k]
                PS[i, k] = P[i, k] + 0.5 * h * A2[i, k]
        _fused_accel(t + 0.5 * h, QS, PS, prm, lead0, A3)
        for i in range(n):
            for k in range(2):
                VS[i, k] = P[i, k] + 2.0 * VS[i, k] + 2.0 * PS[i, k]
                QS[i, k] = Q[i, k] + h * PS[i, k]
                PS[i, k] = P[i, k] + h * A3[i, k]
        _fused_accel(t + h, QS, PS, prm, lead0, A4)
        for i in range(n):
            for k in range(2):
                Q[i, k] += h / 6.0 * (VS[i, k] + PS[i, k])
                P[i, k] += h / 6.0 * (UC[i, k] + 2.0 * A2[i, k] + 2.0 * A3[i, k] + A4[i, k])
        # real agents: RK4 with the control held
        for i in range(n):
            x = X[i]
            u0, u1, ki, pa = U[i, 0], U[i, 1], kind[i], PA[i]
            _fused_agent_f(ki, t, x, u0, u1, pa, d1)
            for s in range(6):
                xt[s] = x[s] + 0.5 * h * d1[s]
            _fused_agent_f(ki, t + 0.5 * h, xt, u0, u1, pa, d2)
            for s in range(6):
                xt[s] = x[s] + 0.5 * h * d2[s]
            _fused_agent_f(ki, t + 0.5 * h, xt, u0, u1, pa, d3)
            for s in range(6):
                xt[s] = x[s] + h * d3[s]
            _fused_agent_f(ki, t + h, xt, u0, u1, pa, d4)
            for s in range(6):
                x[s] += h / 6.0 * (d1[s] + 2.0 * d2[s] + 2.0 * d3[s] + d4[s])
                if not abs(x[s]) <= bound:
                    return step + 1
    return n_steps


def fused_inputs(fw, h: float):
    """Arguments of :func:`fused_loop` for ``fw`` (checks that it is the loop written there)."""
    n, d = fw.n_agents, fw.dim
    if d != 2 or not isinstance(fw.law, FlockingAlgorithm2):
        raise TypeError("the fused loop is written for Algorithm 2 in the plane")
    ctrls = [fw.tracker.controller_for(a) for a in fw.agents]
    kind = np.empty(n, np.int64)
    PA = np.zeros((n, 8))
    L1 = np.zeros((n, 2, 11))
    for i, (a, c) in enumerate(zip(fw.agents, ctrls)):
        if isinstance(a, VaryingGainAgent):
            kind[i] = KIND_VARYING_GAIN
        elif isinstance(a, InternalDynamicsAgent):
            kind[i] = KIND_INTERNAL
        else:
            raise TypeError(f"agent {i}: the fused loop has no {type(a).__name__}")
        PA[i, : a.params.size] = a.params
        pk = c.pack(h)
        lay = c.layout()
        sizes = tuple(lay.sizes[k] for k in ("m", "nf", "nr", "dg"))
        if sizes != (2, 2, 4, 1):
            raise RuntimeError(
                f"agent {i}: the fused loop needs the diagonal 2-channel design, sizes {sizes}"
            )
        Ad, Ph, Ks, Fa, Fb, Fc, Fd, Bm, Bi, Kg = (
            pk[lay.param_slice(k)].reshape(lay.param_shape(k))
            for k in ("ad", "ph", "ks", "fa", "fb", "fc", "fd", "bm", "bi", "kg")
        )
        for k in range(2):
            L1[i, k] = (
                Ad[k, k],
                Ph[k, k],
                Ks[k, k],
                Fa[k, k],
                Fb[k, k],
                Fc[k, k],
                Fd[k, k],
                Bm[k, k],
                Bi[k, k],
                Kg[k, k],
                Kg[k, 2 + k],
            )
    n_sample = round(ctrls[0].T_s / h)
    prm = np.concatenate([fw.law.pack(), [fw.topology.radius**2]])
    lead0 = fw.leader.ravel().copy()
    return n_sample, prm, lead0, float(fw.K_q), kind, PA, L1


def fused_run(fw, t_final: float, h: float, bound: float = 1e6):
    """Run :func:`fused_loop` from ``fw``'s initial state.

    Returns the final ``(q_ideal, p_ideal, x)`` and the wall time of the loop alone
    (the controllers' matrices computed before, as ``simulate_s`` of the library).
    """
    n_sample, prm, lead0, kq, kind, PA, L1 = fused_inputs(fw, h)
    Q, P, X = fw.q0.copy(), fw.p0.copy(), np.ascontiguousarray(fw.x0, dtype=float).copy()
    n_steps = round(t_final / h)
    t0 = time.perf_counter()
    done = fused_loop(n_steps, h, n_sample, prm, lead0, kq, Q, P, X, kind, PA, L1, bound)
    seconds = time.perf_counter() - t0
    if done != n_steps:
        raise RuntimeError(f"fused loop: a real state left the bound at step {done}")
    return Q, P, X, seconds


def _rel(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def agreement(n_agents: int = 50, t_final: float = 0.2, h: float = 1e-4) -> dict:
    """Final states of ``simulate_framework``, the NumPy loop and the fused loop compared.

    Returns ``{"numpy": {...}, "fused": {...}, "ok": bool, "numpy_s": float,
    "reference": FrameworkResult}``: relative differences of ``q_ideal``,
    ``p_ideal`` and ``x`` against the library at ``t_final``, and whether every
    one is within :data:`TOL_NUMPY` / :data:`TOL_FUSED`.
    """
    fw = build(n_agents)
    ref = simulate_framework(fw, t_final=t_final, h=h, record_every=round(t_final / h))
    if not ref.ok:
        raise RuntimeError(f"simulate_framework: {ref.status}: {ref.message}")
    lib = (ref.q_ideal[-1], ref.p_ideal[-1], ref.x[-1])
    *got_np, numpy_s = numpy_run(fw, t_final, h)
    got_fused = fused_run(fw, t_final, h)[:3]
    names = ("q_ideal", "p_ideal", "x")
    out = {
        "numpy": {k: _rel(a, b) for k, a, b in zip(names, got_np, lib)},
        "fused": {k: _rel(a, b) for k, a, b in zip(names, got_fused, lib)},
        "numpy_s": numpy_s,
        "reference": ref,
    }
    out["ok"] = all(v <= TOL_NUMPY for v in out["numpy"].values()) and all(
        v <= TOL_FUSED for v in out["fused"].values()
    )
    return out


def in_turn(runs: dict, repeat: int) -> dict[str, list[float]]:
    """Each of ``runs`` (name -> a function returning its seconds) timed ``repeat``
    times, the runs taken in turn within each round, so that a slow phase of the
    machine falls on all of them alike; compare the best (smallest) times."""
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            times[name].append(run())
    return times


def _simulate_s(fw, t_final: float, h: float, keep: dict, name: str, **kw) -> float:
    res = simulate_framework(fw, t_final=t_final, h=h, record_every=100, **kw)
    keep[name] = res
    return res.attrs["timing"]["simulate_s"]


def network_overhead(fw, t_final: float, h: float, repeat: int = 1):
    """Best simulate times of ``fw`` on the perfect network and with a 10 ms delay (at
    most ``min(100 h, t_final)``) and 10 % Bernoulli loss on every link (both loops
    compiled or loaded first, then timed in turn ``repeat`` times), and the lossy
    run's network statistics."""
    import dataclasses

    from l1coord.framework.network import CommModel

    warm = min(100 * h, t_final)
    tau = round(min(0.01, warm) / h) * h  # 10 ms (shorter on a tiny horizon)
    lossy = dataclasses.replace(fw, comm=CommModel(tau=tau, p_loss=0.1, seed=1))
    for f in (fw, lossy):  # compile or load
        simulate_framework(f, t_final=warm, h=h, record_every=1)
    keep: dict = {}
    times = in_turn(
        {
            "perfect": lambda: _simulate_s(fw, t_final, h, keep, "perfect"),
            "lossy": lambda: _simulate_s(lossy, t_final, h, keep, "lossy"),
        },
        repeat,
    )
    return min(times["perfect"]), min(times["lossy"]), keep["lossy"].attrs["network"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, default=50)
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--short", type=float, default=0.2, help="NumPy horizon [s]")
    ap.add_argument(
        "--network-t-final",
        type=float,
        default=None,
        help="horizon of the network-overhead pair (perfect and imperfect network) [s]; "
        "default --t-final",
    )
    ap.add_argument(
        "--ideal-every",
        type=int,
        default=10,
        help="multirate variant: ideal step H = ideal_every * h",
    )
    ap.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="rounds of the timed runs, taken in turn; the best time of each is compared",
    )
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"argument --repeat: expected a number of rounds >= 1, got {args.repeat}")
    h = 1e-4
    fw = build(args.agents)
    fw_scratch = build(args.agents, 0.0)

    check = agreement(args.agents, args.short, h)  # also compiles or loads every loop
    numpy_s = check["numpy_s"]
    simulate_framework(fw_scratch, t_final=min(100 * h, args.t_final), h=h)  # compile or load

    keep: dict = {}
    times = in_turn(
        {
            "l1coord": lambda: _simulate_s(fw, args.t_final, h, keep, "l1coord"),
            "fused": lambda: fused_run(fw, args.t_final, h)[3],
            "scratch": lambda: _simulate_s(fw_scratch, args.t_final, h, keep, "scratch"),
        },
        args.repeat,
    )
    res, scratch = keep["l1coord"], keep["scratch"]
    tm = res.attrs["timing"]
    sim_s, fused_s, ss = min(times["l1coord"]), min(times["fused"]), min(times["scratch"])
    numpy_scaled = numpy_s * args.t_final / args.short
    ratio = numpy_scaled / sim_s
    ratio_fused = sim_s / fused_s
    rounds = [a / b for a, b in zip(times["l1coord"], times["fused"])]
    print(
        f"ch6-flocking-switching: {args.agents} agents, {args.t_final:g} s, "
        f"h = T_s = {h:g} ({round(args.t_final / h)} steps), per-agent L1; best of "
        f"{args.repeat} rounds, the l1coord, fused and from-scratch loops in turn"
    )
    print(
        f"  l1coord: compile/cache load {tm['compile_s']:.2f} s, simulate "
        f"{sim_s:.2f} s  (target < {args.t_final:g} s: "
        f"{'met' if sim_s < args.t_final else 'NOT met'}); status {res.status}"
    )
    print(
        f"  hand-fused Numba loop (practical limit): {fused_s:.2f} s; "
        f"l1coord / fused = {ratio_fused:.2f}x  (target <= 1.1x: "
        f"{'met' if ratio_fused <= 1.1 else 'NOT met'}); per round "
        + ", ".join(f"{r:.2f}x" for r in rounds)
    )
    print(
        f"  NumPy (vectorised over agents): {numpy_s:.2f} s for {args.short:g} s, scaled "
        f"{numpy_scaled:.1f} s"
    )
    print(
        f"  ratio NumPy / l1coord: {ratio:.1f}x  (target >= 5x: "
        f"{'met' if ratio >= 5 else 'NOT met'})"
    )
    for name, tol in (("numpy", TOL_NUMPY), ("fused", TOL_FUSED)):
        errs = check[name]
        good = all(v <= tol for v in errs.values())
        print(
            f"  agreement of {name} on {args.short:g} s (max relative difference): "
            + ", ".join(f"{k} {v:.2e}" for k, v in errs.items())
            + f"  -> {'agree' if good else 'DISAGREE'} (tolerance {tol:g})"
        )
    print(f"  tracking: max ||q_i - q_i^id|| = {res.tracking_error().max():.4f} m")
    same = all(
        np.array_equal(scratch.signals[k], res.signals[k]) for k in ("q_ideal", "p_ideal", "x")
    )
    print(
        f"  l1coord with the graph searched from scratch at every evaluation (no Verlet "
        f"list): simulate {ss:.2f} s, {ss / fused_s:.2f}x the fused loop; the same run bit "
        f"for bit: {'yes' if same else 'NO'}"
    )
    m = args.ideal_every
    multi = simulate_framework(fw, t_final=args.t_final, h=h, ideal_every=m, record_every=100)
    mt = multi.attrs["timing"]
    dq = np.abs(multi.q - res.q).max()
    print(
        f"  multirate (ideal step {m * h:g} s, trackers and agents {h:g} s): simulate "
        f"{mt['simulate_s']:.2f} s ({sim_s / mt['simulate_s']:.2f}x the single "
        f"rate); max |q_multi - q_single| = {dq:.2e} m against the tracking bound "
        f"{res.tracking_error().max():.4f} m; status {multi.status}"
    )
    t_net = args.network_t_final or args.t_final
    perfect_s, lossy_s, stats = network_overhead(fw, t_net, h, args.repeat)
    extra = lossy_s / perfect_s - 1.0
    print(
        f"  network ({t_net:g} s, best of {args.repeat} in turn; tau = 10 ms, Bernoulli "
        "loss 0.1, broadcast every step): "
        f"simulate {lossy_s:.2f} s against {perfect_s:.2f} s on the perfect network, "
        f"{100 * extra:+.0f} %  (target <= +30 %: {'met' if extra <= 0.3 else 'NOT met'}); "
        f"delivery ratio {stats['delivery_ratio']:.3f}"
    )
    if not check["ok"] or not same:
        print("agreement: FAILED")
        return 1
    print("agreement: ok")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
