"""Benchmark: the framework's agents in separate processes over Zenoh, on the wall clock.

What it measures
----------------
``ch7-consensus`` with ``N`` agents (default 20) in ``P`` processes (default 20, one agent
each), the chapter-2 L1 tracker at ``h = T_s = 1e-4``, broadcast period ``T_c = 10 ms``,
no modelled delay or loss, on the real-time clock (:mod:`l1coord.distributed`): every
process steps its agent in compiled chunks between broadcast steps and is paced by the
wall clock.  Reported: the largest lag behind the wall clock of any process, the CPU
time per process over the run (as a fraction of one core), the message rate the
recorder saw, the loopback latency (p50, p99) of the messages at the agents, fault
events, and the coordination: the largest tracking error ``||q_i - q_i^id||`` and the
largest distance between the real-time run's ideal positions and the in-process
framework's (which differ by the transport's latency and the clocks' phase only).

Agreement (:func:`agreement`, also run by the test suite on a tiny problem): a lock-step
run in separate processes equals the in-process framework to ``1e-9``.

Run: ``python benchmarks/distributed_realtime.py [--agents 20] [--processes 20]
[--t-final 5]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from l1coord import scenarios
from l1coord.distributed import Cluster
from l1coord.distributed.scenario import probe
from l1coord.framework import simulate_framework

TOLERANCE = 1e-9


def framework(n_agents: int, t_final: float, T_c: float = 0.01, **extra):
    """The ``ch7-consensus`` framework (L1 tracker) and its run options."""
    params = {"n_agents": n_agents, "t_final": t_final, "T_c": T_c, "record_dt": 0.01, **extra}
    return probe(scenarios.get("ch7-consensus").replace(**params), None)


def agreement(n_agents: int = 4, processes: int = 1, t_final: float = 0.01) -> float:
    """Largest difference of a lock-step run in ``processes`` processes from the
    in-process framework (ideal and real states)."""
    fw, opts = framework(n_agents, t_final, T_c=0.005, tau=0.005, record_dt=0.001)
    ref = simulate_framework(fw, **opts)
    with Cluster(processes) as cluster:
        res = cluster.run(fw, opts)
    return float(
        max(np.max(np.abs(res.signals[k] - ref.signals[k])) for k in ("q_ideal", "p_ideal", "x"))
    )


def realtime(n_agents: int, processes: int, t_final: float) -> dict:
    fw, opts = framework(n_agents, t_final)
    t0 = time.perf_counter()
    ref = simulate_framework(fw, **opts)
    in_process_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    with Cluster(processes, clock="realtime") as cluster:
        start_s = time.perf_counter() - t0
        res = cluster.run(fw, opts)
    d = res.attrs["distributed"]
    err = np.linalg.norm(res.q - res.q_ideal, axis=-1)
    cpu = np.array(list(d["cpu_s"].values()))
    loop = np.array(list(d["loop_cpu_s"].values()))
    return {
        "agents": n_agents,
        "processes": processes,
        "t_final_s": t_final,
        "status": str(res.status),
        "start_processes_s": start_s,
        "run_wall_s": d["wall_s"],
        "max_lag_s": d["max_lag_s_any"],
        "cpu_s_per_process": {"mean": float(cpu.mean()), "max": float(cpu.max())},
        "loop_thread_cpu_s_per_process": {"mean": float(loop.mean()), "max": float(loop.max())},
        "messages_seen_by_recorder": d["messages_seen_by_recorder"],
        "message_rate_per_s": d["messages_seen_by_recorder"] / t_final,
        "latency_at_agents_ms": d["latency_at_agents"],
        "transport_gaps": int(sum(d["transport_gaps_per_sender"])),
        "events": d["events"],
        "max_tracking_error_m": float(np.nanmax(err)),
        "max_ideal_deviation_from_in_process_m": float(
            np.nanmax(np.abs(res.q_ideal - ref.q_ideal))
        ),
        "in_process_run_s": in_process_s,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, default=20)
    ap.add_argument("--processes", type=int, default=20)
    ap.add_argument("--t-final", type=float, default=5.0)
    args = ap.parse_args(argv)
    diff = agreement()
    print(f"agreement (lock step, 1 process): {diff:.3g} (tolerance {TOLERANCE:g})")
    out = realtime(args.agents, args.processes, args.t_final)
    print(json.dumps(out, indent=2))
    return 0 if diff <= TOLERANCE and out["status"] == "success" else 1


if __name__ == "__main__":
    sys.exit(main())
