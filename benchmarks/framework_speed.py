"""Benchmark: the chapter-5 framework loop against a NumPy implementation of the same closed loop.

What it measures
----------------
``ch6-flocking-switching`` at full size: 50 ideal agents under Olfati-Saber's
Algorithm 2 with the proximity graph recomputed at every RK4 stage, 50
heterogeneous uncertain agents (varying-gain and internal-dynamics models),
each with its own chapter-2 L1 tracker, single rate ``h = T_s = 1e-4``, 30 s
(3 * 10^5 steps), recording every 100th step.

* ``l1coord``: :func:`l1coord.framework.simulate_framework` (one compiled loop);
  compile (or cache load) and simulation times reported separately.
* ``numpy``: the same closed loop written with NumPy arrays vectorised over the
  agents (dense all-pairs flocking forces, the L1 trackers' exact ZOH matrices
  taken from :meth:`L1OutputFeedback.pack`, the agents' dynamics written out in
  NumPy), run on a shortened horizon and scaled linearly to 30 s.  Both runs are
  compared on the short horizon (positions and velocities of ideal and real
  agents, to a relative tolerance of 1e-9: the summation order differs).

Targets: the 30-s run under 30 s (faster than real time), and at least 5x the
NumPy implementation.  A multirate variant (agents stepped at ``h`` and the
adaptive law at a longer ``T_s``) is already covered by ``T_s = n h``; a
separate multirate integrator of the ideal network is not implemented.

Run: ``python benchmarks/framework_speed.py [--short 0.2] [--t-final 30]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from l1coord import scenarios
from l1coord.framework import Framework, simulate_framework
from l1coord.potentials import P_A, P_B, P_C, P_C1, P_C2, P_D_ALPHA, P_EPS, P_H_ALPHA, P_R_ALPHA
from l1coord.scenarios.ch6 import grid_positions
from l1coord.scenarios.framework_scenarios import _trackers, initial_rng, make_agents
from l1coord.cooperative import FlockingAlgorithm2
from l1coord.graphs import ProximityTopology
from l1coord.models.agents import VaryingGainAgent
from l1coord.potentials import FlockingParams


def build(n: int):
    """The framework of ``ch6-flocking-switching`` (defaults, seed None) with ``n`` agents."""
    spec = scenarios.make("ch6-flocking-switching", n_agents=n)
    values = spec.sampled_values(None)
    rng = initial_rng(None)
    q0 = grid_positions(n, values["spacing"], values["jitter"], rng)
    p0 = rng.uniform(-values["speed"], values["speed"], q0.shape)
    prm = FlockingParams(c1=values["c1"])
    leader = np.array([[values["leader_x"], values["leader_y"]],
                       [values["leader_vx"], values["leader_vy"]], [0.0, 0.0]])
    agents = make_agents(values, "affine", n, None)
    tracker = _trackers(values, agents)["l1"]
    fw = Framework(law=FlockingAlgorithm2(prm), topology=ProximityTopology(prm.r),
                   agents=agents, tracker=tracker, q0=q0, p0=p0, K_q=values["K_q"],
                   leader=leader)
    return fw


# ----------------------------------------------------------------------- NumPy loop
def _flock_accel(t, q, p, prm, leader0):
    eps, apb, amb, c = prm[P_EPS], prm[P_A] + prm[P_B], prm[P_A] - prm[P_B], prm[P_C]
    h, d_alpha, r_alpha = prm[P_H_ALPHA], prm[P_D_ALPHA], prm[P_R_ALPHA]
    dq = q[None, :, :] - q[:, None, :]          # q_j - q_i, (i, j, dim)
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
    qr = leader0[:dim] + leader0[dim:2 * dim] * t
    pr = leader0[dim:2 * dim]
    return out - prm[P_C1] * (q - qr) - prm[P_C2] * (p - pr)


def _agents_f(t, x, u, P, vg):
    """Vectorised dynamics: VaryingGainAgent rows where ``vg``, InternalDynamicsAgent elsewhere."""
    d = 2
    q, v = x[:, :d], x[:, d:2 * d]
    dx = np.zeros_like(x)
    dx[:, :d] = v
    # varying gain: p = (dim, g0, g1, w, phase, c_d, d0, d1)
    gain = P[:, 1] * (1.0 + P[:, 2] * np.sin(P[:, 3] * t + P[:, 4]))
    fv = (gain[:, None] * u - P[:, 5, None] * v * np.abs(v)
          + P[:, 6, None] * np.sin(q) * np.cos(v) + P[:, 7, None])
    # internal dynamics: p = (dim, a, b, c, e, l), z = x[:, 4:6]
    z = x[:, 2 * d:3 * d]
    fi = (-P[:, 1, None] * v + P[:, 2, None] * (1.0 + P[:, 3, None] * np.tanh(z)) * u
          + P[:, 4, None] * z)
    fz = -P[:, 5, None] * z + v + 0.2 * np.sin(q)
    dx[:, d:2 * d] = np.where(vg[:, None], fv, fi)
    dx[:, 2 * d:3 * d] = np.where(vg[:, None], 0.0, fz)
    return dx


def numpy_run(fw, t_final: float, h: float):
    """The framework closed loop in NumPy, vectorised over agents (the template's step order)."""
    n, d = fw.n_agents, fw.dim
    ctrls = [fw.tracker.controller_for(a) for a in fw.agents]
    packs = [c.pack(h) for c in ctrls]
    m, nf, nr = (int(v) for v in packs[0][:3])
    sizes = [m * m, m * m, m * m, nf * nf, nf * m, m * nf, m * m, m * m, m * m, m * nr]
    cuts = np.cumsum([3] + sizes)
    mats = [np.stack([pk[cuts[k]:cuts[k + 1]] for pk in packs]) for k in range(len(sizes))]
    shp = [(m, m), (m, m), (m, m), (nf, nf), (nf, m), (m, nf), (m, m), (m, m), (m, m), (m, nr)]
    Ad, Ph, Ks, Fa, Fb, Fc, Fd, Bm, Bi, Kg = (M.reshape((n,) + s) for M, s in zip(mats, shp))
    n_sample = int(round(ctrls[0].T_s / h))
    prm = fw.law.pack()
    lead0 = fw.leader.ravel().copy() if fw.leader.ndim > 1 else fw.leader.copy()
    nx = fw.x0.shape[1]
    P = np.zeros((n, max(a.params.size for a in fw.agents)))
    for i, a in enumerate(fw.agents):
        P[i, :a.params.size] = a.params
    vg = np.array([isinstance(a, VaryingGainAgent) for a in fw.agents])
    X = fw.x0.copy()
    Q, Pv = fw.q0.copy(), fw.p0.copy()
    KQ = fw.K_q
    mv = lambda M, x: np.einsum("nij,nj->ni", M, x)  # noqa: E731
    y = X[:, d:2 * d]
    yhat = y.copy()
    sig = np.zeros((n, m))
    eta = np.zeros((n, nf))
    n_steps = int(round(t_final / h))
    for k in range(n_steps + 1):
        t = k * h
        uc = _flock_accel(t, Q, Pv, prm, lead0)
        v, q = X[:, d:2 * d], X[:, :d]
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
    assert nx == X.shape[1]
    return Q, Pv, X


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, default=50)
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--short", type=float, default=0.2, help="NumPy horizon [s]")
    ap.add_argument("--ideal-every", type=int, default=10,
                    help="multirate variant: ideal step H = ideal_every * h")
    args = ap.parse_args(argv)
    h = 1e-4
    fw = build(args.agents)

    # agreement on the short horizon
    short = simulate_framework(fw, t_final=args.short, h=h, record_every=1)
    t0 = time.perf_counter()
    Qn, Pn, Xn = numpy_run(fw, args.short, h)
    numpy_s = time.perf_counter() - t0
    errs = {"q_ideal": np.abs(short.q_ideal[-1] - Qn).max() / np.abs(Qn).max(),
            "p_ideal": np.abs(short.p_ideal[-1] - Pn).max() / np.abs(Pn).max(),
            "x": np.abs(short.x[-1] - Xn).max() / np.abs(Xn).max()}
    agree = all(v < 1e-9 for v in errs.values())

    res = simulate_framework(fw, t_final=args.t_final, h=h, record_every=100)
    tm = res.attrs["timing"]
    numpy_scaled = numpy_s * args.t_final / args.short
    ratio = numpy_scaled / tm["simulate_s"]
    print(f"ch6-flocking-switching: {args.agents} agents, {args.t_final:g} s, "
          f"h = T_s = {h:g} ({int(round(args.t_final / h))} steps), per-agent L1")
    print(f"  l1coord: compile/cache load {tm['compile_s']:.2f} s, simulate "
          f"{tm['simulate_s']:.2f} s  (target < {args.t_final:g} s: "
          f"{'met' if tm['simulate_s'] < args.t_final else 'NOT met'}); status {res.status}")
    print(f"  NumPy (vectorised over agents): {numpy_s:.2f} s for {args.short:g} s, scaled "
          f"{numpy_scaled:.1f} s")
    print(f"  ratio NumPy / l1coord: {ratio:.1f}x  (target >= 5x: "
          f"{'met' if ratio >= 5 else 'NOT met'})")
    print("  agreement on the short horizon (max relative difference): "
          + ", ".join(f"{k} {v:.2e}" for k, v in errs.items())
          + f"  -> {'agree' if agree else 'DISAGREE'} (tolerance 1e-9)")
    print(f"  tracking: max ||q_i - q_i^id|| = {res.tracking_error().max():.4f} m")
    m = args.ideal_every
    multi = simulate_framework(fw, t_final=args.t_final, h=h, ideal_every=m, record_every=100)
    mt = multi.attrs["timing"]
    dq = np.abs(multi.q - res.q).max()
    print(f"  multirate (ideal step {m * h:g} s, trackers and agents {h:g} s): simulate "
          f"{mt['simulate_s']:.2f} s ({tm['simulate_s'] / mt['simulate_s']:.2f}x the single "
          f"rate); max |q_multi - q_single| = {dq:.2e} m against the tracking bound "
          f"{res.tracking_error().max():.4f} m; status {multi.status}")
    return 0 if agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
