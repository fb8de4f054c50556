"""Speed of the chapter-2 closed loop (section 2.4), four ways in one run.

1. l1coord's engine (generated, compiled, cached loop);
2. a plain NumPy loop of the same equations (shortened horizon, scaled up);
3. ``scipy.integrate.solve_ivp`` on the plant, stepped per adaptation interval
   (shortened horizon, scaled up);
4. a hand-written Numba loop: every state a scalar local, one RK4 step per
   ``T_s``, the adaptive law sampled every step -- the reference for speed.

All four use the same discretisation (control held over each step, predictor
and filter stepped exactly, which for the diagonal ``A_m = -100 I`` and
``W = -I`` are scalar exponentials), so they must agree closely; the script
checks that (:func:`agreement`, also run by the test suite on a tiny horizon),
prints wall times and ratios to ours, and exits with status 1 when an
implementation disagrees.

Run:  python benchmarks/ch2_speed.py [--t-final 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from l1coord.l1 import L1OutputFeedback
from l1coord.models import Ch2MimoPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate

A_M, K, TS = -100.0, 80.0, 1e-5
BM = (1.0, 5.0)


def controller():
    return L1OutputFeedback(A_m=A_M * np.eye(2), B_m=np.diag(BM), W=-np.eye(2), k=K, T_s=TS)


def _scalars(h):
    ad = math.exp(A_M * h)
    ph = (ad - 1.0) / A_M
    ks = -math.exp(A_M * TS) / ((math.exp(A_M * TS) - 1.0) / A_M)
    fa = math.exp(-K * h)
    fb = 1.0 - fa  # filter eta' = -k eta + k sigma, exact
    return ad, ph, ks, fa, fb


@njit(cache=True)
def _f(t, x1, x2, x3, x4, u1, u2):
    d1 = -math.tanh(0.5 * x1) + (5.0 + math.cos(x1 * u1)) * u1 + 0.1
    d2 = 0.3 * u2 + 0.1 * math.exp(-3.0 * t)
    d3 = (-2.0 + math.sin(x1 * x4)) * x3 + x1 * u1
    d4 = 0.5 * u2 - math.sin(x4) * math.exp(-x3 * x3)
    return d1, d2, d3, d4


@njit(cache=True)
def handwritten(n_steps, h, ad, ph, ks, fa, fb, rec_every, out):
    x1 = x2 = x3 = x4 = 0.0
    yh1 = yh2 = 0.0
    e1 = e2 = 0.0
    for k in range(n_steps):
        t = k * h
        r1 = math.sin(t)
        r2 = math.sin(t)
        s1 = ks * (yh1 - x1)
        s2 = ks * (yh2 - x2)
        u1 = (100.0 * r1 - e1) / 1.0
        u2 = (100.0 * r2 - e2) / 5.0
        if k % rec_every == 0:
            j = k // rec_every
            out[j, 0] = x1
            out[j, 1] = x2
            out[j, 2] = u1
            out[j, 3] = u2
        yh1 = ad * yh1 + ph * (1.0 * u1 + s1)
        yh2 = ad * yh2 + ph * (5.0 * u2 + s2)
        e1 = fa * e1 + fb * s1
        e2 = fa * e2 + fb * s2
        a1, a2, a3, a4 = _f(t, x1, x2, x3, x4, u1, u2)
        b1, b2, b3, b4 = _f(
            t + 0.5 * h,
            x1 + 0.5 * h * a1,
            x2 + 0.5 * h * a2,
            x3 + 0.5 * h * a3,
            x4 + 0.5 * h * a4,
            u1,
            u2,
        )
        c1, c2, c3, c4 = _f(
            t + 0.5 * h,
            x1 + 0.5 * h * b1,
            x2 + 0.5 * h * b2,
            x3 + 0.5 * h * b3,
            x4 + 0.5 * h * b4,
            u1,
            u2,
        )
        d1, d2, d3, d4 = _f(t + h, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, u1, u2)
        x1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        x3 += h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        x4 += h / 6.0 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
    return x1, x2, x3, x4


def _f_np(t, x, u):
    return np.array(
        [
            -np.tanh(0.5 * x[0]) + (5.0 + np.cos(x[0] * u[0])) * u[0] + 0.1,
            0.3 * u[1] + 0.1 * np.exp(-3.0 * t),
            (-2.0 + np.sin(x[0] * x[3])) * x[2] + x[0] * u[0],
            0.5 * u[1] - np.sin(x[3]) * np.exp(-(x[2] ** 2)),
        ]
    )


def _np_controller(t, x, yh, eta, sc):
    """One step of the L1 controller in NumPy: the control and the advanced (yhat, eta)."""
    ad, ph, ks, fa, fb = sc
    bm = np.array(BM)
    r = np.array([np.sin(t), np.sin(t)])
    s = ks * (yh - x[:2])
    u = (100.0 * r - eta) / bm
    return u, ad * yh + ph * (bm * u + s), fa * eta + fb * s


def numpy_loop(n_steps, h):
    sc = _scalars(h)
    x = np.zeros(4)
    yh = np.zeros(2)
    eta = np.zeros(2)
    for k in range(n_steps):
        t = k * h
        u, yh, eta = _np_controller(t, x, yh, eta, sc)
        k1 = _f_np(t, x, u)
        k2 = _f_np(t + h / 2, x + h / 2 * k1, u)
        k3 = _f_np(t + h / 2, x + h / 2 * k2, u)
        k4 = _f_np(t + h, x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def scipy_loop(n_steps, h):
    sc = _scalars(h)
    x = np.zeros(4)
    yh = np.zeros(2)
    eta = np.zeros(2)
    for k in range(n_steps):
        t = k * h
        u, yh, eta = _np_controller(t, x, yh, eta, sc)
        sol = solve_ivp(
            lambda tt, xx, u=u: _f_np(tt, xx, u),
            (t, t + h),
            x,
            method="RK45",
            rtol=1e-10,
            atol=1e-12,
        )
        x = sol.y[:, -1]
    return x


#: Largest ``max |x - x_ours|`` at the end of the horizon, per implementation.
TOLERANCES = {"hand": 1e-9, "numpy": 1e-9, "solve_ivp": 1e-6}


def agrees(devs: dict) -> bool:
    """Every deviation within :data:`TOLERANCES` (a NaN fails)."""
    return all(devs[k] <= tol for k, tol in TOLERANCES.items())


def _ours_final(n_steps: int) -> np.ndarray:
    res = simulate(
        Ch2MimoPlant(), controller(), Sinusoid(size=2), t_final=n_steps * TS, record_every=n_steps
    )
    return res["x"][-1]


def agreement(n_hand: int = 2_000, n_numpy: int = 2_000, n_scipy: int = 200) -> dict:
    """``max |x - x_ours|`` of each baseline after its number of steps (``h = T_s``)."""
    sc = _scalars(TS)
    out = np.zeros((n_hand // 10 + 1, 4))
    devs = {
        "hand": np.max(
            np.abs(np.array(handwritten(n_hand, TS, *sc, 10, out)) - _ours_final(n_hand))
        ),
        "numpy": np.max(np.abs(numpy_loop(n_numpy, TS) - _ours_final(n_numpy))),
        "solve_ivp": np.max(np.abs(scipy_loop(n_scipy, TS) - _ours_final(n_scipy))),
    }
    return {k: float(v) for k, v in devs.items()}


def end_to_end() -> tuple[float, float]:
    """Wall time of ``l1coord run ch2-mimo`` in a fresh process: empty cache, then warm."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(
            os.environ,
            NUMBA_CACHE_DIR=os.path.join(tmp, "numba"),
            L1COORD_CACHE_DIR=os.path.join(tmp, "loops"),
        )
        times = []
        for _ in range(2):
            t0 = time.perf_counter()
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "l1coord.cli",
                    "run",
                    "ch2-mimo",
                    "--out",
                    os.path.join(tmp, "out"),
                    "--quiet",
                ],
                env=env,
                check=True,
            )
            times.append(time.perf_counter() - t0)
    return times[0], times[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-cli", action="store_true", help="skip the end-to-end CLI timing")
    args = ap.parse_args(argv)
    h = TS
    n = int(round(args.t_final / h))

    ctrl, plant, ref = controller(), Ch2MimoPlant(), Sinusoid(size=2)
    t0 = time.perf_counter()
    res = simulate(plant, ctrl, ref, t_final=args.t_final, record_every=10)
    first = time.perf_counter() - t0
    ours = min(
        simulate(plant, ctrl, ref, t_final=args.t_final, record_every=10).attrs["timing"][
            "simulate_s"
        ]
        for _ in range(args.repeat)
    )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    sc = _scalars(h)
    out = np.zeros((n // 10 + 1, 4))
    handwritten(10, h, *sc, 10, out)  # compile
    hand = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        xh = handwritten(n, h, *sc, 10, out)
        hand.append(time.perf_counter() - t0)
    hand = min(hand)

    n_np = min(n, 20_000)
    t0 = time.perf_counter()
    x_np = numpy_loop(n_np, h)
    t_np = (time.perf_counter() - t0) * n / n_np
    n_sp = min(n, 1_000)
    t0 = time.perf_counter()
    x_sp = scipy_loop(n_sp, h)
    t_sp = (time.perf_counter() - t0) * n / n_sp

    # agreement: each against our engine on the same horizon
    x_end = res["x"][-1]
    dev_hand = np.max(np.abs(np.array(xh) - x_end))
    short = simulate(plant, ctrl, ref, t_final=n_np * h, record_every=n_np)
    dev_np = np.max(np.abs(x_np - short["x"][-1]))
    short = simulate(plant, ctrl, ref, t_final=n_sp * h, record_every=n_sp)
    dev_sp = np.max(np.abs(x_sp - short["x"][-1]))

    print(f"chapter-2 loop, {n} steps (T_s = h = {h:g}, {args.t_final:g} s)")
    print(f"{'implementation':<34}{'time [s]':>12}{'ratio to ours':>16}{'max |dx|':>12}")
    rows = [
        ("l1coord engine", ours, 0.0),
        ("hand-written Numba (reference)", hand, dev_hand),
        (f"NumPy loop (x{n / n_np:.0f} scaled)", t_np, dev_np),
        (f"solve_ivp per T_s (x{n / n_sp:.0f} scaled)", t_sp, dev_sp),
    ]
    for name, t, dev in rows:
        print(f"{name:<34}{t:>12.3f}{t / ours:>16.2f}{dev:>12.2e}")
    print(f"ours / hand-written = {ours / hand:.2f} (target <= 1.2)")
    print(f"first simulate() in this process (compile or cache load + run): {first:.2f} s")
    print(f"peak memory (RSS) of this process: {peak_mb:.0f} MB (target < 500 MB)")
    if not args.skip_cli:
        cold, warm = end_to_end()
        print(
            f"l1coord run ch2-mimo end to end: {cold:.2f} s with an empty cache (target < 10),"
            f" {warm:.2f} s afterwards (target < 5)"
        )
    ok = agrees({"hand": dev_hand, "numpy": dev_np, "solve_ivp": dev_sp})
    print("agreement:", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
