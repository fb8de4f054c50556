"""Loop template of the single-plant engine (see :mod:`l1coord.sim.codegen`).

A template is the source of the functions that run a closed loop; it refers
to kernels by their aliases, and the loop's module is built from declared
parts (:func:`single_loop_kernels`), never by editing the template's text.

Single-plant loop aliases: ``plant_f`` (``f(t, x, u, p, dx)``), ``plant_g``
(``g(t, x, p, y)``), ``plant_exact`` (``step(t, x, u, p, h, xnew)``, only for the
exact stepper), ``reference`` (``r(t, pr, ref)``), ``ctrl_init``,
``ctrl_sample``, ``ctrl_control``, ``ctrl_advance`` (docs/kernels.md);
``plant_step`` (one step of the chosen method,
:func:`l1coord.sim.steppers.stepper_source`) and ``input_delay``.

Input delay (``input_delay`` bound to :func:`ring_input_delay`): the loop
functions take a ring buffer ``ubuf`` (``n_buf`` rows of controller outputs,
``n_buf >= n + 2``) and ``dly = (n, a)`` for a delay ``tau = (n + a) h`` with
``n`` whole steps and ``0 <= a < 1``.  Over step ``k`` the plant receives
``(1 - a) u[k - n] + a u[k - n - 1]`` -- the mean over the step of the
controller's held output delayed by ``tau`` -- and zero for indices before the
start (the controller is off before ``t = 0``).  With ``a = 0`` the delayed
value is copied, with no arithmetic, so ``tau = 0`` reproduces the undelayed
loop bit for bit.  Without a delay, :func:`no_input_delay` hands the
controller's output itself to the plant (``ubuf`` and ``dly`` are unused).
"""

from __future__ import annotations

from .codegen import Kernel
from .steppers import STEPPER_NAMES, stepper_source

__all__ = [
    "SINGLE_LOOP",
    "STEPPER_NAMES",
    "single_loop_kernels",
    "no_input_delay",
    "ring_input_delay",
    "delay_steps",
]

SINGLE_LOOP = '''
@njit(cache=True)
def run_chunk(k0, k1, n_total, h, n_sample, rec_every, bound,
              x, cs, p, pc, pr, y, u, ref, T, X, Y, U, R, CS, info, ubuf, dly):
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
    ud = np.empty(u.shape[0])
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
            for s in range(nx):  # element by element: no broadcast code to compile
                X[j, s] = x[s]
            for s in range(y.shape[0]):
                Y[j, s] = y[s]
            for s in range(u.shape[0]):
                U[j, s] = u[s]
            for s in range(ref.shape[0]):
                R[j, s] = ref[s]
            for s in range(cs.shape[0]):
                CS[j, s] = cs[s]
            j += 1
        c_r += 1
        if c_r == rec_every:
            c_r = 0
        if k == n_total:
            return 0
        ctrl_advance(t, y, ref, u, pc, cs)
        ua = input_delay(k, u, ubuf, dly, ud)
        plant_step(t, x, ua, p, h, d1, d2, d3, d4, xt)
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
              x, cs, p, pc, pr, y, u, ref, T, X, Y, U, R, CS, info, ubuf, dly):
    """Independent runs in parallel: every array has a leading run axis."""
    for r in prange(x.shape[0]):
        if info[r, 2] != 0:
            continue
        status = run_chunk(k0, k1, n_total, h, n_sample, rec_every, bound,
                           x[r], cs[r], p[r], pc[r], pr[r], y[r], u[r], ref[r],
                           T[r], X[r], Y[r], U[r], R[r], CS[r], info[r], ubuf[r], dly[r])
        if status != 0:
            info[r, 2] = status


@njit(cache=True, parallel=True)
def initialise_batch(h, x, cs, p, pc, pr, y, ref):
    for r in prange(x.shape[0]):
        initialise(h, x[r], cs[r], p[r], pc[r], pr[r], y[r], ref[r])
'''


def no_input_delay(k, u, ubuf, dly, ud):
    """The plant receives the controller's output ``u`` itself."""
    return u


def ring_input_delay(k, u, ubuf, dly, ud):
    """Store ``u`` of step ``k`` in the ring buffer; write what the plant receives into
    ``ud`` and return it (module docstring)."""
    nu = u.shape[0]
    nd = int(dly[0])
    fr = dly[1]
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
    return ud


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


def single_loop_kernels(method: str, n_states: int, delay: bool) -> dict[str, Kernel]:
    """The loop's own parts: ``plant_step`` (one step of ``method`` over ``n_states``) and
    ``input_delay`` (the delay line when ``delay``)."""
    f = "plant_exact" if method == "exact" else "plant_f"
    return {
        "plant_step": Kernel(
            source=stepper_source(method, "plant_step", f, n_states),
            role=f"{method} stepper",
            uses=(f,),
        ),
        "input_delay": Kernel(
            func=ring_input_delay if delay else no_input_delay, role="input delay line"
        ),
    }
