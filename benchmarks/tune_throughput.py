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
3. ``processes, no Dask``: as many plain processes of one thread each as the
   cluster has workers, taking the next design when free (a
   :class:`concurrent.futures.ProcessPoolExecutor`): the machine's own ceiling
   for this work, since two compiled simulations can share the machine's cores
   worse than two independent arithmetic loops do;
4. ``cluster``: a local Dask cluster of one single-threaded worker per core.

Warm, steady state: the compile cache is primed with one design first and every
worker evaluates one design before timing.  The modes are timed in turn,
``--repeat`` rounds, and each mode's best round is compared: this machine's speed
varies by up to a half between back-to-back runs of the same work.  Agreement:
every design's evaluation (objective terms, margin, condition) must be the same,
value for value, in every mode (:func:`agreement` checks it on two tiny designs
and is run by the test suite).  The script exits with status 1 when a design
differs.

Compare against: the one-thread serial mode (target: the cluster at least 1.8x
its throughput on two cores); the threaded serial mode and the plain processes
are printed beside it, the latter as the ceiling that Dask's share is measured
against.

Run: ``python benchmarks/tune_throughput.py [--designs 18] [--repeat 3] [--workers N]
[--no-margin]``.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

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


def _evaluate_job(job: tuple) -> dict:
    from l1coord.tune import evaluate_design

    return evaluate_design(*job)


def _warm(job: tuple, barrier) -> int:
    """Evaluate ``job``, then wait for the other processes: each process warms once."""
    _evaluate_job(job)
    barrier.wait()
    return os.getpid()


class Processes:
    """``workers`` plain one-thread processes evaluating designs, each warmed first."""

    def __init__(self, workers: int, warm: list[tuple]):
        import multiprocessing

        from l1coord.sweeps.execute import _worker_env

        ctx = multiprocessing.get_context("spawn")
        self._manager = ctx.Manager()
        saved = dict(os.environ)
        os.environ.update(_worker_env())  # what a cluster worker gets: one Numba thread
        # the processes import this script by its name (also when it was loaded by path)
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        try:
            self._pool = ProcessPoolExecutor(workers, mp_context=ctx)
            barrier = self._manager.Barrier(workers, timeout=600)
            pids = list(self._pool.map(_warm, warm * workers, [barrier] * workers))
        finally:
            del sys.path[0]
            os.environ.clear()
            os.environ.update(saved)
        if len(set(pids)) != workers:
            raise RuntimeError(f"expected {workers} warmed processes, got {len(set(pids))}")
        self.width = workers

    def map(self, jobs: list[tuple]) -> list[dict]:
        return list(self._pool.map(_evaluate_job, jobs))

    def close(self):
        self._pool.shutdown()
        self._manager.shutdown()


def _timed(pool, jobs: list[tuple]) -> tuple[float, list[dict]]:
    t = time.perf_counter()
    out = evaluate(pool, jobs)
    return time.perf_counter() - t, out


def differences(a: list[dict], b: list[dict]) -> list[str]:
    """Indices and keys of the evaluations that differ (timings left out)."""
    out = [] if len(a) == len(b) else ["<count>"]
    for i, (x, y) in enumerate(zip(a, b)):
        keys = (set(x) | set(y)) - set(_TIMING_KEYS)
        out += [f"{i}:{k}" for k in sorted(keys) if x.get(k) != y.get(k)]
    return out


def agreement(workers: int = 2) -> list[str]:
    """Differences between the serial evaluations of two tiny designs and those of the
    plain processes and of the cluster."""
    from l1coord.tune import _Pool

    jobs = _jobs(designs(2), [0, 1], False, {"t_final": 0.02})
    serial = evaluate(_Pool("serial", None, None), jobs)
    if any(ev["status"] != "success" for ev in serial):
        return ["<failed serial evaluation>"]
    processes = Processes(workers, jobs[:1])
    try:
        plain = evaluate(processes, jobs)
    finally:
        processes.close()
    pool = _Pool("local", None, workers)
    try:
        cluster = evaluate(pool, jobs)
    finally:
        pool.close()
    return [f"processes {d}" for d in differences(serial, plain)] + differences(serial, cluster)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=18)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=3, help="rounds; each mode's best counts")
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
    best = {m: float("inf") for m in ("serial", "threaded", "processes", "cluster")}
    runs: dict[str, list] = {}
    with contextlib.ExitStack() as stack:
        processes = Processes(args.workers, warm)
        stack.callback(processes.close)
        pool = _Pool("local", None, args.workers)
        stack.callback(pool.close)
        evaluate(pool, warm * pool.width)  # every worker loads the compiled loops
        for _ in range(args.repeat):
            numba.set_num_threads(1)
            try:
                t, runs["serial"] = _timed(serial_pool, jobs)
            finally:
                numba.set_num_threads(threads)
            best["serial"] = min(best["serial"], t)
            t, runs["threaded"] = _timed(serial_pool, jobs)
            best["threaded"] = min(best["threaded"], t)
            t, runs["processes"] = _timed(processes, jobs)
            best["processes"] = min(best["processes"], t)
            t, runs["cluster"] = _timed(pool, jobs)
            best["cluster"] = min(best["cluster"], t)
        width = pool.width

    n = len(jobs)
    serial = runs["serial"]
    failed = [i for i, ev in enumerate(serial) if ev["status"] != "success"]
    diff = [
        f"{m} {d}"
        for m in ("threaded", "processes", "cluster")
        for d in differences(serial, runs[m])
    ]
    print(
        f"{n} ch2-mimo designs, {len(seeds)} seeds each, delay margin {'on' if margin else 'off'},"
        f" {width} workers, best of {args.repeat} rounds"
    )
    label = {
        "serial": "serial, one thread",
        "threaded": f"serial, {threads} threads",
        "processes": f"{width} processes, no Dask",
        "cluster": "local cluster",
    }
    for m, t in best.items():
        print(f"  {label[m]:<23}{n / t:6.3f} designs/s  ({t:.1f} s)")
    print(
        f"  cluster / one-thread serial:   {best['serial'] / best['cluster']:.2f}x (target >= 1.8x)"
    )
    print(f"  cluster / threaded serial:     {best['threaded'] / best['cluster']:.2f}x")
    print(
        f"  processes / one-thread serial: {best['serial'] / best['processes']:.2f}x"
        " (the machine's ceiling for this work)"
    )
    print(
        f"  cluster / processes:           {best['processes'] / best['cluster']:.2f} (Dask's share)"
    )
    if failed:
        print(f"  failed designs: {failed}")
    print("  agreement: " + ("ok" if not diff and not failed else f"FAILED {diff}"))
    return 0 if not diff and not failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
