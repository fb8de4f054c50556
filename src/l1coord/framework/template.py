"""The compiled loop of the chapter-5 framework (see :mod:`l1coord.framework.core`).

Aliases: ``agent_f`` (``f(kind, t, x, u, p, dx)``, dispatching on the model kind),
``ctrl_init``, ``ctrl_sample``, ``ctrl_control``, ``ctrl_advance`` (the tracker's
kernels, one parameter and state row per agent), and the ideal network's
``ideal_accel``/``ideal_advance`` (imported from l1coord.cooperative).

Per step ``k`` (``t = k h``):

1. ideal accelerations ``u^c(t)`` from the ideal states only (the one place where
   information is exchanged: the graph is read or recomputed here);
2. per agent: the measurement ``y = (v, q)``; tracking reference ``y* = p^id + K_q (q^id - q)``,
   ``y*' = u^c + K_q (p^id - v)``; the tracker's sample (every ``T_s``) and
   control, held over the step;
3. record; 4. advance the trackers; 5. advance the ideal network (RK4 or
   Euler, as the ideal-only integrator); 6. advance every agent by RK4 with its
   held control; 7. check every agent's state.

Input delay (``network_loop_source(delay=True)``): ``run_chunk`` takes a ring
buffer ``UB`` (``n_buf`` rows of every agent's control) and ``dly = (n, a)``, and
each agent receives the control of the single-plant delay line
(:mod:`l1coord.sim.templates`): ``(1 - a) u[k - n] + a u[k - n - 1]``, zero before
``t = 0``; ``a = 0`` copies, so ``tau = 0`` is the undelayed loop bit for bit.

Multirate (``m_ideal > 1``): the ideal network steps by ``H = m_ideal h`` at every
``m_ideal``-th step (the same integrator, so its states at those times are the
ideal-only run's with step ``H``), evaluating its accelerations at both ends;
between them the trackers read ``q^id`` and ``p^id`` from cubic Hermite
interpolation (``O(H^4)``) and ``u^c`` from linear interpolation (``O(H^2)``).
"""

from __future__ import annotations

__all__ = ["NETWORK_LOOP", "network_loop_source"]

NETWORK_LOOP = '''
from l1coord.cooperative._ideal_step import _leader_at, ideal_accel, ideal_advance


@njit(cache=True)
def run_chunk(k0, k1, n_total, h, n_sample, rec_every, bound, ideal_method, m_ideal,
              law_id, prm, radius, work, indptr, indices, weights, leader0, t0_leader,
              Q, P, kind, X, PP, CS, PC, KQ, Y, U, REF, lead, UC, S, MR,
              T_r, Q_r, P_r, X_r, U_r, REF_r, CS_r, L_r, info):
    """Advance the framework from step k0 to k1 (exclusive), recording every rec_every-th.

    With ``m_ideal > 1`` the ideal network takes one step ``H = m_ideal h`` every
    ``m_ideal`` steps (its state at the step's start and end in ``MR``) and the
    trackers read its state at ``t`` from cubic Hermite interpolation.

    Returns 0 (ran), 1 (an agent diverged: info = [step, agent, state]) or
    2 (ideal agents collided: info = [step, agent, -1]).
    """
    n, d = Q.shape
    nx = X.shape[1]
    d1 = np.zeros(nx)
    d2 = np.zeros(nx)
    d3 = np.zeros(nx)
    d4 = np.zeros(nx)
    xt = np.zeros(nx)
    c_s = k0 % n_sample
    c_r = k0 % rec_every
    c_i = k0 % m_ideal
    big = m_ideal * h
    j = (k0 + rec_every - 1) // rec_every
    for k in range(k0, min(k1, n_total + 1)):
        t = k * h
        if m_ideal == 1:
            st, indices, weights = ideal_accel(law_id, t, Q, P, prm, radius, work, indptr,
                                               indices, weights, leader0, t0_leader, lead, UC)
            if st >= 0:
                info[0] = k
                info[1] = st
                info[2] = -1
                return 2
        else:
            if c_i == 0:
                # one ideal step of H from t: MR = (q, p at t + H; q0, p0, u0 at t; u1 at t + H)
                st, indices, weights = ideal_accel(law_id, t, MR[0], MR[1], prm, radius, work,
                                                   indptr, indices, weights, leader0,
                                                   t0_leader, lead, MR[4])
                if st >= 0:
                    info[0] = k
                    info[1] = st
                    info[2] = -1
                    return 2
                MR[2, :, :] = MR[0]
                MR[3, :, :] = MR[1]
                if k < n_total:
                    st, indices, weights = ideal_advance(law_id, prm, radius, work, indptr,
                                                         indices, weights, MR[0], MR[1],
                                                         leader0, t0_leader, t, big,
                                                         ideal_method, lead, MR[4], S[0],
                                                         S[1], S[2], S[3], S[4], S[5])
                    if st < 0:
                        st, indices, weights = ideal_accel(law_id, t + big, MR[0], MR[1], prm,
                                                           radius, work, indptr, indices,
                                                           weights, leader0, t0_leader, lead,
                                                           MR[5])
                    if st >= 0:  # within this ideal step [t, t + H]
                        info[0] = k
                        info[1] = st
                        info[2] = -1
                        return 2
            tau = c_i / m_ideal
            h00 = (2.0 * tau - 3.0) * tau * tau + 1.0
            h10 = ((tau - 2.0) * tau + 1.0) * tau
            h01 = (3.0 - 2.0 * tau) * tau * tau
            h11 = (tau - 1.0) * tau * tau
            for i in range(n):
                for a in range(d):
                    Q[i, a] = (h00 * MR[2, i, a] + h10 * big * MR[3, i, a]
                               + h01 * MR[0, i, a] + h11 * big * MR[1, i, a])
                    P[i, a] = (h00 * MR[3, i, a] + h10 * big * MR[4, i, a]
                               + h01 * MR[1, i, a] + h11 * big * MR[5, i, a])
                    UC[i, a] = (1.0 - tau) * MR[4, i, a] + tau * MR[5, i, a]
            _leader_at(leader0, t0_leader, t, lead)
            c_i += 1
            if c_i == m_ideal:
                c_i = 0
        for i in range(n):
            for a in range(d):
                Y[i, a] = X[i, d + a]
                Y[i, d + a] = X[i, a]
                ys = P[i, a] + KQ[i] * (Q[i, a] - X[i, a])
                REF[i, a] = ys
                REF[i, d + a] = UC[i, a] + KQ[i] * (P[i, a] - X[i, d + a])
            if c_s == 0:
                ctrl_sample(t, Y[i], REF[i], PC[i], CS[i])
            ctrl_control(t, Y[i], REF[i], PC[i], CS[i], U[i])
        c_s += 1
        if c_s == n_sample:
            c_s = 0
        if c_r == 0:
            T_r[j] = t
            Q_r[j, :, :] = Q
            P_r[j, :, :] = P
            X_r[j, :, :] = X
            U_r[j, :, :] = U
            REF_r[j, :, :] = REF
            CS_r[j, :, :] = CS
            L_r[j, :] = lead
            j += 1
        c_r += 1
        if c_r == rec_every:
            c_r = 0
        if k == n_total:
            return 0
        for i in range(n):
            ctrl_advance(t, Y[i], REF[i], U[i], PC[i], CS[i])
        if m_ideal == 1:
            st, indices, weights = ideal_advance(law_id, prm, radius, work, indptr, indices,
                                                 weights, Q, P, leader0, t0_leader, t, h,
                                                 ideal_method, lead, UC, S[0], S[1], S[2],
                                                 S[3], S[4], S[5])
            if st >= 0:
                info[0] = k + 1
                info[1] = st
                info[2] = -1
                return 2
        for i in range(n):
            x = X[i]
            u = U[i]
            p = PP[i]
            ki = kind[i]
            for s in range(nx):  # an agent with fewer states leaves its padding at rest
                d1[s] = 0.0
                d2[s] = 0.0
                d3[s] = 0.0
                d4[s] = 0.0
            agent_f(ki, t, x, u, p, d1)
            for s in range(nx):
                xt[s] = x[s] + 0.5 * h * d1[s]
            agent_f(ki, t + 0.5 * h, xt, u, p, d2)
            for s in range(nx):
                xt[s] = x[s] + 0.5 * h * d2[s]
            agent_f(ki, t + 0.5 * h, xt, u, p, d3)
            for s in range(nx):
                xt[s] = x[s] + h * d3[s]
            agent_f(ki, t + h, xt, u, p, d4)
            for s in range(nx):
                x[s] += h / 6.0 * (d1[s] + 2.0 * d2[s] + 2.0 * d3[s] + d4[s])
            for s in range(nx):
                if not (abs(x[s]) <= bound):
                    info[0] = k + 1
                    info[1] = i
                    info[2] = s
                    return 1
    return 0


@njit(cache=True)
def initialise(X, Y, REF, PC, CS, Q, P, KQ):
    n, d = Q.shape
    for i in range(n):
        for a in range(d):
            Y[i, a] = X[i, d + a]
            Y[i, d + a] = X[i, a]
            REF[i, a] = P[i, a] + KQ[i] * (Q[i, a] - X[i, a])
            REF[i, d + a] = 0.0
        ctrl_init(0.0, Y[i], REF[i], PC[i], CS[i])
'''


_DELAY = """        nb = UB.shape[0]
        slot = k % nb
        kd = k - nd
        for i in range(n):
            for a in range(d):
                UB[slot, i, a] = U[i, a]
                if kd < 0:
                    UD[i, a] = 0.0
                elif fr == 0.0:
                    UD[i, a] = UB[kd % nb, i, a]
                elif kd == 0:
                    UD[i, a] = (1.0 - fr) * UB[0, i, a]
                else:
                    UD[i, a] = ((1.0 - fr) * UB[kd % nb, i, a]
                                + fr * UB[(kd - 1) % nb, i, a])
"""


_ADVANCE = (
    "        for i in range(n):\n            ctrl_advance(t, Y[i], REF[i], U[i], PC[i], CS[i])\n"
)


def network_loop_source(delay: bool = False) -> str:
    """Source of the framework loop (with the input delay line when ``delay``)."""
    if not delay:
        return NETWORK_LOOP
    src = NETWORK_LOOP
    for a, b in (
        ("CS_r, L_r, info):", "CS_r, L_r, info, UB, dly):"),
        (
            "    xt = np.zeros(nx)\n",
            "    xt = np.zeros(nx)\n    UD = np.zeros((n, d))\n"
            "    nd = int(dly[0])\n    fr = dly[1]\n",
        ),
        (_ADVANCE, _ADVANCE + _DELAY),
        ("            u = U[i]\n", "            u = UD[i]\n"),
    ):
        if src.count(a) != 1:
            raise RuntimeError(f"framework loop template: cannot place the delay line at {a!r}")
        src = src.replace(a, b)
    return src


def dispatch_source(n_kinds: int) -> str:
    """Source of ``agent_f(kind, t, x, u, p, dx)`` calling ``agent_f0 .. agent_f{n-1}``."""
    lines = ["def agent_f(kind, t, x, u, p, dx):"]
    for i in range(n_kinds):
        kw = "if" if i == 0 else "elif"
        if i == n_kinds - 1 and n_kinds > 1:
            lines.append("    else:")
        else:
            lines.append(f"    {kw} kind == {i}:")
        lines.append(f"        agent_f{i}(t, x, u, p, dx)")
    return "\n".join(lines) + "\n"
