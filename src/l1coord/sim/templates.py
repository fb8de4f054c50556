"""Loop templates of the compiled engine (see :mod:`l1coord.sim.codegen`).

A template is the source of the functions that run a closed loop; it refers
to kernels by their aliases.  The plant-stepping code is chosen when the loop
is generated (``{step}``), so a compiled loop contains only the stepper it uses.

Single-plant loop aliases: ``plant_f`` (``f(t, x, u, p, dx)``), ``plant_g``
(``g(t, x, p, y)``), ``plant_exact`` (``step(t, x, u, p, h, xnew)``, only for the
exact stepper), ``reference`` (``r(t, pr, ref)``), ``ctrl_init``,
``ctrl_sample``, ``ctrl_control``, ``ctrl_advance`` (docs/kernels.md).

Input delay (``single_loop_source(..., delay=True)``): the loop functions take
two more arguments, a ring buffer ``ubuf`` (``n_buf`` rows of controller outputs,
``n_buf >= n + 2``) and ``dly = (n, a)`` for a delay ``tau = (n + a) h`` with
``n`` whole steps and ``0 <= a < 1``.  Over step ``k`` the plant receives
``(1 - a) u[k - n] + a u[k - n - 1]`` -- the mean over the step of the
controller's held output delayed by ``tau`` -- and zero for indices before the
start (the controller is off before ``t = 0``).  With ``a = 0`` the delayed
value is copied, with no arithmetic, so ``tau = 0`` reproduces the undelayed
loop bit for bit.
"""

from __future__ import annotations

__all__ = ["SINGLE_LOOP", "STEPPERS", "single_loop_source", "delay_steps"]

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


_DELAY_WRITE = """
        nb = ubuf.shape[0]
        slot = k % nb
        for i in range(nu):
            ubuf[slot, i] = u[i]
        kd = k - nd
        if kd < 0:
            for i in range(nu):
                ud[i] = 0.0
        elif fr == 0.0:
            for i in range(nu):
                ud[i] = ubuf[kd % nb, i]
        elif kd == 0:
            for i in range(nu):
                ud[i] = (1.0 - fr) * ubuf[0, i]
        else:
            for i in range(nu):
                ud[i] = (1.0 - fr) * ubuf[kd % nb, i] + fr * ubuf[(kd - 1) % nb, i]
"""


def _delayed(src: str) -> str:
    """The loop source with the input delay line (see the module docstring)."""
    src = src.replace("R, CS, info):", "R, CS, info, ubuf, dly):")
    src = src.replace(
        "T[r], X[r], Y[r], U[r], R[r], CS[r], info[r])",
        "T[r], X[r], Y[r], U[r], R[r], CS[r], info[r],\n"
        "                           ubuf[r], dly[r])",
    )
    src = src.replace(
        "    xt = np.empty(nx)\n",
        "    xt = np.empty(nx)\n    nu = u.shape[0]\n    ud = np.empty(nu)\n"
        "    nd = int(dly[0])\n    fr = dly[1]\n",
        1,
    )
    src = src.replace(
        "        ctrl_advance(t, y, ref, u, pc, cs)\n",
        "        ctrl_advance(t, y, ref, u, pc, cs)\n" + _DELAY_WRITE.strip("\n") + "\n",
        1,
    )
    return src


def delay_steps(tau: float, h: float) -> tuple[int, float]:
    """``(n, a)`` with ``tau = (n + a) h``, ``n`` whole and ``0 <= a < 1``.

    A ``tau`` within ``1e-9`` steps of a whole number of steps is taken as that
    number (``a = 0``, no interpolation).
    """
    q = tau / h
    n = round(q)
    if abs(q - n) <= 1e-9 * max(1.0, q):
        return int(n), 0.0
    n = int(q // 1.0)
    return n, float(q - n)


def single_loop_source(stepper: str, n_states: int, delay: bool = False) -> str:
    """The single-plant loop with the stepper spliced in and the state size as a constant.

    With ``delay=True`` the plant receives the controller output through the
    input delay line (module docstring).
    """
    step = STEPPERS[stepper]
    if delay:
        step = step.replace(", u, p,", ", ud, p,")
    src = SINGLE_LOOP.replace("{step}", step.strip("\n"))
    if delay:
        src = _delayed(src)
    return src.replace("nx = x.shape[0]", f"nx = {int(n_states)}")
