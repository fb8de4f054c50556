"""Cost of one ``step`` of the exported chapter-2 controller, against the engine, in one run.

1. The ``ch2-mimo`` controller (section 2.4) is exported as C99 (:func:`l1coord.export.to_c`)
   and a small C driver calls ``l1c_step`` 10^7 times, timed in C with ``clock()``
   (not through a foreign-function call); compiled with ``-O2 -march=native`` (Numba
   compiles for the host processor too; ISO C mode keeps ``a * b + c`` uncontracted);
2. the engine's own compiled controller kernels (the same ``sample``/``control``/``advance``
   the simulation loop inlines, specialised to the design's sizes) run the same driver
   loop in Numba, timed the same way;
3. the engine's whole closed-loop step (controller, RK4 plant, reference, recording) is
   timed by :func:`l1coord.sim.simulate`.

Both drivers feed the controller the same synthetic measurements and references and
fold ``u`` into a checksum; the checksums must be equal bit for bit, and the exported
code, replayed over a simulation's recorded measurements, must return the simulation's
control (:func:`agreement`, also run by the test suite on a tiny problem).  The script
prints microseconds per step (the best of ``--repeat`` runs of each) and the ratios, and
exits with status 1 when a check fails.

Run:  python benchmarks/export_step.py [--steps 10000000] [--t-final 1]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit

from l1coord import scenarios
from l1coord.export import to_c
from l1coord.export.check import CFLAGS, c_compiler, deviation, replay
from l1coord.export.designs import scenario_design
from l1coord.sim import simulate

#: The exported step's budget on the machine the issue names [microseconds].
TARGET_US = 0.2


def design():
    """The ``ch2-mimo`` design at its nominal values."""
    return scenario_design(scenarios.get("ch2-mimo"))


DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "l1c.h"

/* inputs of step k: a slowly varying reference and a measurement fed back from u */
int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 10000000L;
    long k;
    int i;
    l1c_state s;
    l1c_real y[L1C_NUM_Y] = {0};
    l1c_real r[L1C_NUM_REF] = {0};
    l1c_real u[L1C_NUM_U] = {0};
    double acc = 0.0;
    clock_t c0, c1;
    l1c_init(&s, y, r);
    c0 = clock();
    for (k = 0; k < n; ++k) {
        for (i = 0; i < L1C_NUM_REF; ++i) {
            r[i] = (double)(k & 1023) * 1e-3;
        }
        for (i = 0; i < L1C_NUM_Y; ++i) {
            y[i] = 1e-3 * u[i % L1C_NUM_U];
        }
        l1c_step(&s, y, r, u);
        acc += u[0];
    }
    c1 = clock();
    printf("%.17g %.17g\n", (double)(c1 - c0) / CLOCKS_PER_SEC, acc);
    return 0;
}
"""


def build_driver(export, directory, optimise=("-O2", "-march=native")) -> str:
    """Compile the C driver with the exported files (``optimise`` and the warning flags)."""
    export.write(directory)
    with open(f"{directory}/driver.c", "w") as fh:
        fh.write(DRIVER)
    exe = f"{directory}/driver"
    cmd = [c_compiler(), *CFLAGS, *optimise, "driver.c", "l1c.c", "-o", exe, "-lm"]
    subprocess.run(cmd, cwd=directory, check=True, capture_output=True, text=True)
    return exe


def c_step_cost(exe: str, n: int) -> tuple[float, float]:
    """(seconds, checksum) of ``n`` steps of the C driver."""
    out = subprocess.run([exe, str(n)], check=True, capture_output=True, text=True).stdout
    sec, acc = (float(v) for v in out.split())
    return sec, acc


def engine_kernels(ctrl, h: float):
    """A Numba driver over the engine's compiled kernels, the loop of :data:`DRIVER`."""
    kern = ctrl.kernels()
    lay = ctrl.layout()
    init, sample, control, advance = (
        njit(inline="always")(lay.specialised(kern[a].func))
        for a in ("ctrl_init", "ctrl_sample", "ctrl_control", "ctrl_advance")
    )
    n_sample = ctrl.sample_steps(h)

    @njit
    def drive(n, pc, cs, y, r, u):
        init(0.0, y, r, pc, cs)
        acc = 0.0
        c_s = 0
        for k in range(n):
            for i in range(r.shape[0]):
                r[i] = float(k & 1023) * 1e-3
            for i in range(y.shape[0]):
                y[i] = 1e-3 * u[i % u.shape[0]]
            t = k * h
            if c_s == 0:
                sample(t, y, r, pc, cs)
            c_s += 1
            if c_s == n_sample:
                c_s = 0
            control(t, y, r, pc, cs, u)
            advance(t, y, r, u, pc, cs)
            acc += u[0]
        return acc

    def run(n):
        pc = ctrl.pack(h)
        cs = np.zeros(lay.n_state)
        y, r, u = np.zeros(ctrl.n_outputs), np.zeros(ctrl.n_ref), np.zeros(ctrl.n_inputs)
        t0 = time.process_time()
        acc = drive(n, pc, cs, y, r, u)
        return time.process_time() - t0, acc

    return run


def engine_closed_loop_cost(d, t_final: float) -> float:
    """Seconds per step of :func:`l1coord.sim.simulate` (compiled loop, compile excluded)."""
    kw = dict(t_final=t_final, h=d.h, method=d.method, record_every=1000)
    simulate(d.plant, d.controller, d.reference, **{**kw, "t_final": 100 * d.h})  # compile
    res = simulate(d.plant, d.controller, d.reference, **kw)
    return res.attrs["timing"]["simulate_s"] / round(t_final / d.h)


def agreement(n_replay: int = 2_000, n_drive: int = 5_000) -> dict:
    """The checks: replay deviation against a simulation of ``n_replay`` steps, and the C
    and Numba drivers' checksums after ``n_drive`` steps."""
    d = design()
    ex = to_c(d.controller, d.h)
    res = simulate(
        d.plant, d.controller, d.reference, t_final=n_replay * d.h, h=d.h, record_every=1
    )
    dev = deviation(replay(ex, res["y"], res["r"]), res["u"])
    with tempfile.TemporaryDirectory() as tmp:
        _, acc_c = c_step_cost(build_driver(ex, tmp), n_drive)
    _, acc_nb = engine_kernels(d.controller, d.h)(n_drive)
    return {"replay_deviation": dev, "checksum_c": acc_c, "checksum_engine": acc_nb}


def agrees(check: dict) -> bool:
    """Replay within 1e-12 relative and equal checksums (a NaN fails)."""
    return bool(
        check["replay_deviation"] <= 1e-12 and check["checksum_c"] == check["checksum_engine"]
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=10_000_000, help="steps of the drivers")
    ap.add_argument("--t-final", type=float, default=1.0, help="horizon of the simulate run [s]")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of each driver (best)")
    args = ap.parse_args(argv)
    d = design()
    ex = to_c(d.controller, d.h)
    check = agreement()
    with tempfile.TemporaryDirectory() as tmp:
        exe = build_driver(ex, tmp)
        c_step_cost(exe, 1000)  # warm
        runs_c = [c_step_cost(exe, args.steps) for _ in range(args.repeat)]
    run_nb = engine_kernels(d.controller, d.h)
    run_nb(1000)  # compile
    runs_nb = [run_nb(args.steps) for _ in range(args.repeat)]
    sec_c, acc_c = min(runs_c)
    sec_nb, acc_nb = min(runs_nb)
    loop_s = engine_closed_loop_cost(d, args.t_final)
    us_c = 1e6 * sec_c / args.steps
    us_nb = 1e6 * sec_nb / args.steps
    print(f"ch2-mimo controller, {args.steps:.3g} steps (h = {d.h:g} s, T_s = {ex.T_s:g} s)")
    print(f"  exported C step (C loop, -O2 -march=native): {us_c:.4f} us/step")
    print(f"  engine's compiled kernels (Numba loop):         {us_nb:.4f} us/step")
    print(f"  engine's closed-loop step (simulate, RK4): {1e6 * loop_s:.4f} us/step")
    ratio_step = us_c / (1e6 * loop_s)
    print(f"  ratio C / engine kernels: {us_c / us_nb:.3f}; C / engine step: {ratio_step:.3f}")
    print(
        f"  target <= {TARGET_US} us/step: {'met' if us_c <= TARGET_US else 'NOT met'}; "
        f"no slower than the engine's kernels: {'yes' if us_c <= us_nb else 'NO'}"
    )
    ok = agrees(check) and acc_c == acc_nb
    print(
        f"  agreement: replay deviation {check['replay_deviation']:.3g}, checksums "
        f"{'equal' if acc_c == acc_nb else f'differ ({acc_c!r} vs {acc_nb!r})'}"
    )
    if not ok:
        print("export_step: the exported step disagrees with the engine", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
