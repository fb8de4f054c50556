"""Loop templates of the compiled engine (see :mod:`l1coord.sim.codegen`).

A template is the source of the functions that run a closed loop; it refers
to kernels by their aliases.  The plant-stepping code is chosen when the loop
is generated (``{step}``), so a compiled loop contains only the stepper it uses.

Single-plant loop aliases: ``plant_f`` (``f(t, x, u, p, dx)``), ``plant_g``
(``g(t, x, p, y)``), ``plant_exact`` (``step(t, x, u, p, h, xnew)``, only for the
exact stepper), ``reference`` (``r(t, pr, ref)``), ``ctrl_init``,
``ctrl_sample``, ``ctrl_control``, ``ctrl_advance`` (docs/kernels.md).
"""

from __future__ import annotations

__all__ = ["SINGLE_LOOP", "STEPPERS", "single_loop_source"]

STEPPERS = {
    "rk4": """
        plant_f(t, x, u, p, d1)
        for i in range(nx):
            xt[i] = x[i] + 0.5 * h * d1[i]
        plant_f(t + 0.5 * h, xt, u, p, d2)
        for i in range(nx):
            xt[i] = x[i] + 0.5 * h * d2[i]
        plant_f(t + 0.5 * h, xt, u, p, d3)
        for i in range(nx):
            xt[i] = x[i] + h * d3[i]
        plant_f(t + h, xt, u, p, d4)
        for i in range(nx):
            x[i] += h / 6.0 * (d1[i] + 2.0 * d2[i] + 2.0 * d3[i] + d4[i])
""",
    "euler": """
        plant_f(t, x, u, p, d1)
        for i in range(nx):
            x[i] += h * d1[i]
""",
    "exact": """
        plant_exact(t, x, u, p, h, xt)
        for i in range(nx):
            x[i] = xt[i]
""",
}

SINGLE_LOOP = '''
@njit(cache=True)
def run_chunk(k0, k1, n_total, h, n_sample, rec_every, bound,
              x, cs, p, pc, pr, y, u, ref, T, X, Y, U, R, CS, info):
    """Advance one closed loop from step k0 to k1 (exclusive); record every rec_every-th.

    Returns 0 when the steps ran, 1 on divergence (info = [step, state index]).
    Step n_total is only recorded, never advanced.
    """
    nx = x.shape[0]
    d1 = np.empty(nx)
    d2 = np.empty(nx)
    d3 = np.empty(nx)
    d4 = np.empty(nx)
    xt = np.empty(nx)
    c_s = k0 % n_sample
    c_r = k0 % rec_every
    j = (k0 + rec_every - 1) // rec_every
    for k in range(k0, min(k1, n_total + 1)):
        t = k * h
        plant_g(t, x, p, y)
        reference(t, pr, ref)
        if c_s == 0:
            ctrl_sample(t, y, ref, pc, cs)
        c_s += 1
        if c_s == n_sample:
            c_s = 0
        ctrl_control(t, y, ref, pc, cs, u)
        if c_r == 0:
            T[j] = t
            X[j, :] = x
            Y[j, :] = y
            U[j, :] = u
            R[j, :] = ref
            CS[j, :] = cs
            j += 1
        c_r += 1
        if c_r == rec_every:
            c_r = 0
        if k == n_total:
            return 0
        ctrl_advance(t, y, ref, u, pc, cs)
{step}
        for i in range(nx):
            if not (abs(x[i]) <= bound):
                info[0] = k + 1
                info[1] = i
                return 1
    return 0


@njit(cache=True)
def initialise(h, x, cs, p, pc, pr, y, ref):
    plant_g(0.0, x, p, y)
    reference(0.0, pr, ref)
    ctrl_init(0.0, y, ref, pc, cs)


@njit(cache=True, parallel=True)
def run_batch(k0, k1, n_total, h, n_sample, rec_every, bound,
              x, cs, p, pc, pr, y, u, ref, T, X, Y, U, R, CS, info):
    """Independent runs in parallel: every array has a leading run axis."""
    for r in prange(x.shape[0]):
        if info[r, 2] != 0:
            continue
        status = run_chunk(k0, k1, n_total, h, n_sample, rec_every, bound,
                           x[r], cs[r], p[r], pc[r], pr[r], y[r], u[r], ref[r],
                           T[r], X[r], Y[r], U[r], R[r], CS[r], info[r])
        if status != 0:
            info[r, 2] = status


@njit(cache=True, parallel=True)
def initialise_batch(h, x, cs, p, pc, pr, y, ref):
    for r in prange(x.shape[0]):
        initialise(h, x[r], cs[r], p[r], pc[r], pr[r], y[r], ref[r])
'''


def single_loop_source(stepper: str, n_states: int) -> str:
    """The single-plant loop with the stepper spliced in and the state size as a constant."""
    step = STEPPERS[stepper]
    src = SINGLE_LOOP.replace("{step}", step.strip("\n"))
    return src.replace("nx = x.shape[0]", f"nx = {int(n_states)}")
