"""Tuning throughput: trials per second of ``l1coord tune``, serial against a local cluster.

What it measures
----------------
``--trials`` trials of ``l1coord tune ch2-mimo`` over ``k`` and ``T_s`` (each
trial: ``--seeds`` Monte Carlo runs batched into one compiled loop, plus the
delay-margin search of its design), in two modes, in fresh study directories:

1. ``serial``: one process evaluates one trial at a time;
2. ``local cluster``: one single-threaded worker per core, as many trials per
   round as workers.

Warm, steady state, the method of ``sweep_throughput.py``: the compile cache
is primed first (a serial study, then a study of two trials on the cluster, so
that every worker has loaded the loops), and the cluster is started once,
outside the timings, and reached through its scheduler address.

Compare against: the serial mode (target: the cluster at least 1.8x faster on
two cores).

Run: ``python benchmarks/tune_throughput.py [--trials 16] [--seeds 4] [--workers N]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=16)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--t-final", type=float, default=4.0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)

    from l1coord.sweeps._dask import start_local
    from l1coord.sweeps.execute import _worker_env
    from l1coord.tune import tune

    params = ["k=20:320:log", "T_s=1e-4:1e-3:log"]
    fixed = {"t_final": str(args.t_final), "transient": str(args.t_final / 2)}
    kw = dict(seeds=args.seeds, fixed=fixed, constraints=["delay_margin>=0.001"])
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tune("ch2-mimo", params, f"{tmp}/prime1", n_trials=2, executor="serial", **kw)
        t = time.perf_counter()
        tune("ch2-mimo", params, f"{tmp}/serial", n_trials=args.trials, executor="serial", **kw)
        out["serial"] = time.perf_counter() - t
        cluster, client = start_local(args.workers, _worker_env())
        try:
            addr = cluster.scheduler_address
            tune(
                "ch2-mimo",
                params,
                f"{tmp}/prime2",
                n_trials=args.workers,
                executor="cluster",
                scheduler=addr,
                **kw,
            )
            t = time.perf_counter()
            tune(
                "ch2-mimo",
                params,
                f"{tmp}/cluster",
                n_trials=args.trials,
                executor="cluster",
                scheduler=addr,
                **kw,
            )
            out["cluster"] = time.perf_counter() - t
        finally:
            client.close()
            cluster.close()
    n = args.trials
    ratio = out["serial"] / out["cluster"]
    print(
        f"{n} trials of l1coord tune ch2-mimo (k, T_s), {args.seeds} seeds, "
        f"{args.t_final:g} s horizon, {args.workers} workers"
    )
    print(f"  serial          {n / out['serial']:6.3f} trials/s  ({out['serial']:.1f} s)")
    print(f"  local cluster   {n / out['cluster']:6.3f} trials/s  ({out['cluster']:.1f} s)")
    print(f"  cluster / serial throughput {ratio:5.2f}x (target >= 1.8x)")
    out["ratio"] = ratio
    return out


if __name__ == "__main__":
    main()
