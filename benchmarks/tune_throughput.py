"""Tuning throughput: design evaluations serially and on a local Dask cluster.

What it measures
----------------
The evaluations of ``l1coord tune ch2-mimo``: each design (a point of ``k``,
``T_s`` and ``a_m``, from a fixed grid inside the ranges the
README's study searches) runs its Monte Carlo seeds batched through the sweep
engine, the L1 design condition and, by default, its time-delay margin by
simulation, through the same function and the same pool that ``tune`` uses
(:func:`l1coord.tune.evaluate_design`, as many designs in flight as the pool has
workers, a free worker taking the next design at once, the way a study asks its
trials):

1. ``serial, one thread``: one process, one design at a time, Numba limited to one
   thread (the sweep benchmark's serial mode: one core);
2. ``serial``: the same with Numba's threads (what ``--executor serial`` does: a
   design's batched Monte Carlo runs and its delay-margin rounds use every core);
3. ``cluster``: a local Dask cluster of one single-threaded worker per core.

Warm, steady state: the compile cache is primed with one design first and every
worker evaluates one design before timing.  Agreement: every design's
evaluation (objective terms, margin, condition) must be the same, value for
value, in both modes (:func:`agreement` checks it on two tiny designs and is run
by the test suite).  The script exits with status 1 when a design differs.

Compare against: the one-thread serial mode (target: the cluster at least 1.8x
its throughput on two cores); the threaded serial mode is printed beside it.

Run: ``python benchmarks/tune_throughput.py [--designs 8] [--workers N] [--no-margin]``.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time

#: Keys of an evaluation that depend on the run, not the design.
_TIMING_KEYS = ("elapsed_s",)


def designs(n: int) -> list[dict]:
    """``n`` ch2-mimo designs from a fixed grid of ``k``, ``T_s`` and ``a_m`` (``A_m = a_m I``)."""
    from l1coord import scenarios
    from l1coord.tune import design_values

    base = scenarios.get("ch2-mimo")
    grid = itertools.product((40.0, 80.0, 160.0), (1e-4, 5e-5), (-60.0, -100.0, -140.0))
    out = []
    for k, T_s, a_m in itertools.islice(grid, n):
        out.append(design_values(base, {"k": k, "T_s": T_s, "a_m": a_m}))
    return out


def _jobs(points: list[dict], seeds: list, margin: bool, extra: dict) -> list[tuple]:
    return [("ch2-mimo", {**extra, **p}, seeds, None, margin, True) for p in points]


def evaluate(pool, jobs: list[tuple]) -> list[dict]:
    """Evaluate ``jobs`` the way a study runs its trials (:meth:`l1coord.tune._Pool.run`)."""
    return pool.map(jobs)


def differences(a: list[dict], b: list[dict]) -> list[str]:
    """Indices and keys of the evaluations that differ (timings left out)."""
    out = [] if len(a) == len(b) else ["<count>"]
    for i, (x, y) in enumerate(zip(a, b)):
        keys = (set(x) | set(y)) - set(_TIMING_KEYS)
        out += [f"{i}:{k}" for k in sorted(keys) if x.get(k) != y.get(k)]
    return out


def agreement(workers: int = 2) -> list[str]:
    """Differences between serial and cluster evaluations of two tiny designs."""
    from l1coord.tune import _Pool

    jobs = _jobs(designs(2), [0, 1], False, {"t_final": 0.02})
    serial = evaluate(_Pool("serial", None, None), jobs)
    if any(ev["status"] != "success" for ev in serial):
        return ["<failed serial evaluation>"]
    pool = _Pool("local", None, workers)
    try:
        cluster = evaluate(pool, jobs)
    finally:
        pool.close()
    return differences(serial, cluster)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=8)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--t-final", type=float, default=None, help="override the horizon")
    parser.add_argument("--no-margin", action="store_true", help="skip the delay margins")
    args = parser.parse_args(argv)

    from l1coord.sweeps import sweep_seeds
    from l1coord.tune import _Pool

    extra = {} if args.t_final is None else {"t_final": args.t_final}
    seeds = sweep_seeds(args.seeds, 0)
    margin = not args.no_margin
    jobs = _jobs(designs(args.designs), seeds, margin, extra)
    warm = _jobs(designs(1), seeds, margin, extra)

    import numba

    serial_pool = _Pool("serial", None, None)
    evaluate(serial_pool, warm)  # prime the compile cache
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t = time.perf_counter()
        serial = evaluate(serial_pool, jobs)
        t_serial = time.perf_counter() - t
    finally:
        numba.set_num_threads(threads)
    t = time.perf_counter()
    threaded = evaluate(serial_pool, jobs)
    t_threaded = time.perf_counter() - t

    pool = _Pool("local", None, args.workers)
    try:
        evaluate(pool, warm * pool.width)  # every worker loads the compiled loops
        t = time.perf_counter()
        cluster = evaluate(pool, jobs)
        t_cluster = time.perf_counter() - t
        width = pool.width
    finally:
        pool.close()

    n = len(jobs)
    failed = [i for i, ev in enumerate(serial) if ev["status"] != "success"]
    diff = differences(serial, cluster) + [f"threaded {d}" for d in differences(serial, threaded)]
    print(
        f"{n} ch2-mimo designs, {len(seeds)} seeds each, delay margin {'on' if margin else 'off'},"
        f" {width} workers"
    )
    print(f"  serial, one thread     {n / t_serial:6.3f} designs/s  ({t_serial:.1f} s)")
    print(f"  serial, {threads} threads      {n / t_threaded:6.3f} designs/s  ({t_threaded:.1f} s)")
    print(f"  local cluster          {n / t_cluster:6.3f} designs/s  ({t_cluster:.1f} s)")
    print(f"  cluster / one-thread serial: {t_serial / t_cluster:.2f}x (target >= 1.8x)")
    print(f"  cluster / threaded serial:   {t_threaded / t_cluster:.2f}x")
    if failed:
        print(f"  failed designs: {failed}")
    print("  agreement: " + ("ok" if not diff and not failed else f"FAILED {diff}"))
    return 0 if not diff and not failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
