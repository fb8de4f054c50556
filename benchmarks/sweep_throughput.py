"""Sweep throughput: serial, one task per run on a local Dask cluster, and batch mode.

What it measures
----------------
400 runs of ``ch2-mimo`` at ``T_s = 1e-4`` with a 10 s horizon (10^5 steps
each), Monte Carlo over the plant coefficients ``c1..c4`` (seeds from
``SeedSequence(0)``), through :func:`l1coord.sweeps.run_sweep` in three modes:

1. ``serial``: one process, one run at a time (``executor="serial", batch_size=1``);
2. ``cluster, one task per run``: a local Dask cluster of one single-threaded
   worker per core (``batch_size=1``);
3. ``cluster, batch``: the same cluster, runs in batches through the
   scenario's batch runner (automatic batch size).

Warm, steady state: the compile cache is primed first, the cluster is started
once (outside the timings) with ``NUMBA_NUM_THREADS=1`` per worker, and every
worker has loaded both compiled loops before timing.  Dask's overhead per task
is measured two ways: the round trip of tiny tasks submitted one after another,
and (cluster one-task time x workers - serial time) / runs.

Agreement: every mode must store the same dataset as the serial mode, value for
value (:func:`differences`; :func:`agreement` checks the two serial modes on a
tiny sweep and is run by the test suite).  The script exits with status 1 when
a mode differs.

Compare against: the serial mode (target: batch mode at least 1.8x faster on
two cores), and a per-task overhead target below 50 ms.

Run: ``python benchmarks/sweep_throughput.py [--runs 400] [--workers N]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def _noop(x):
    return x


def differences(a, b) -> list[str]:
    """Names of the coordinates and variables of two sweep datasets that differ
    (NaN equal to NaN); empty when they are the same, value for value."""
    import numpy as np

    out = [] if dict(a.sizes) == dict(b.sizes) else ["<sizes>"]
    names = sorted(set(a.coords) | set(b.coords)) + sorted(set(a.data_vars) | set(b.data_vars))
    for name in names:
        if name not in a.variables or name not in b.variables:
            out.append(name)
            continue
        x, y = a[name].values, b[name].values
        nan = x.dtype.kind == "f" and y.dtype.kind == "f"
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=nan):
            out.append(name)
    return out


def agreement(runs: int = 4, t_final: float = 0.2) -> list[str]:
    """Differences between the serial one-task-per-run and the serial batch sweep of
    ``runs`` short ``ch2-mimo`` runs (see :func:`differences`)."""
    from l1coord.sweeps import SweepSpec, run_sweep

    sweep = SweepSpec("ch2-mimo", seeds=runs, base_seed=5, params={"T_s": 1e-4, "t_final": t_final})
    with tempfile.TemporaryDirectory() as tmp:
        one = run_sweep(sweep, f"{tmp}/one", executor="serial", batch_size=1)
        batch = run_sweep(sweep, f"{tmp}/batch", executor="serial", batch_size=runs)
        if one.n_failed or batch.n_failed:
            return ["<failed runs>"]
        return differences(one.dataset, batch.dataset)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=400)
    parser.add_argument("--t-final", type=float, default=10.0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)

    from l1coord.sweeps import SweepSpec, run_sweep
    from l1coord.sweeps._dask import start_local
    from l1coord.sweeps.execute import _worker_env

    params = {"T_s": 1e-4, "t_final": args.t_final}
    sweep = SweepSpec("ch2-mimo", seeds=args.runs, params=params)
    warm = SweepSpec("ch2-mimo", seeds=4 * args.workers, base_seed=1, params=params)
    out = {}
    data = {}
    with tempfile.TemporaryDirectory() as tmp:
        # prime the compile cache (single-run and batch loops)
        run_sweep(warm, f"{tmp}/prime1", executor="serial", batch_size=1)
        run_sweep(warm, f"{tmp}/prime2", executor="serial", batch_size=2)

        t = time.perf_counter()
        data["serial"] = run_sweep(sweep, f"{tmp}/serial", executor="serial", batch_size=1).dataset
        out["serial"] = time.perf_counter() - t
        t = time.perf_counter()
        data["serial_batch"] = run_sweep(sweep, f"{tmp}/serial_batch", executor="serial").dataset
        out["serial_batch"] = time.perf_counter() - t

        cluster, client = start_local(args.workers, _worker_env())
        try:
            addr = cluster.scheduler_address
            for i, bs in enumerate((1, 2)):  # every worker loads both loops
                run_sweep(warm, f"{tmp}/warm{i}", executor="cluster", scheduler=addr, batch_size=bs)
            t = time.perf_counter()
            r1 = run_sweep(sweep, f"{tmp}/one", executor="cluster", scheduler=addr, batch_size=1)
            out["cluster_one_task_per_run"] = time.perf_counter() - t
            data["cluster_one_task_per_run"] = r1.dataset
            t = time.perf_counter()
            rb = run_sweep(sweep, f"{tmp}/batch", executor="cluster", scheduler=addr)
            out["cluster_batch"] = time.perf_counter() - t
            data["cluster_batch"] = rb.dataset
            n_tiny = 200
            client.submit(_noop, -1, pure=False).result()
            t = time.perf_counter()
            for i in range(n_tiny):
                client.submit(_noop, i, pure=False).result()
            tiny = (time.perf_counter() - t) / n_tiny
        finally:
            client.close()
            cluster.close()
    n = args.runs
    serial_per_run = out["serial"] / n
    cluster_per_run = out["cluster_one_task_per_run"] * args.workers / n
    print(f"{n} runs of ch2-mimo, T_s = 1e-4, {args.t_final:g} s horizon, {args.workers} workers")
    print(
        f"  serial (one process)            {n / out['serial']:7.1f} runs/s  "
        f"({out['serial']:.2f} s)"
    )
    print(
        f"  one process, batch mode         {n / out['serial_batch']:7.1f} runs/s  "
        f"({out['serial_batch']:.2f} s)"
    )
    print(
        f"  local cluster, one task per run {n / out['cluster_one_task_per_run']:7.1f} runs/s  "
        f"({out['cluster_one_task_per_run']:.2f} s, {r1.n_tasks} tasks)"
    )
    print(
        f"  local cluster, batch mode       {n / out['cluster_batch']:7.1f} runs/s  "
        f"({out['cluster_batch']:.2f} s, {rb.n_tasks} tasks of {rb.batch_size})"
    )
    ratio = out["serial"] / out["cluster_batch"]
    print(f"  batch / serial throughput       {ratio:7.2f}x (target >= 1.8x)")
    print(
        f"  Dask overhead per task: tiny-task round trip {1e3 * tiny:.1f} ms; "
        f"cluster one-task x workers - serial per run "
        f"{1e3 * (cluster_per_run - serial_per_run):.1f} ms (target < 50 ms)"
    )
    ok = True
    for mode, ds in data.items():
        diff = differences(data["serial"], ds)
        if diff:
            ok = False
            print(f"  DISAGREE: {mode} differs from serial in {', '.join(diff)}")
    print("agreement of every mode with serial:", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
