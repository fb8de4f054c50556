"""The launcher and recorder of a distributed run.

:class:`Cluster` starts ``P`` agent processes (:mod:`l1coord.distributed.worker`)
and is itself the run's recorder: it opens its own Zenoh session, watches every
ideal-state message (latency, message rate), hands each process its jobs, and
merges the processes' parts of each run into one
:class:`~l1coord.framework.FrameworkResult`: the in-process result's signals,
status and network statistics, plus the distributed run's own statistics in
``attrs["distributed"]``.
"""

from __future__ import annotations

import collections
import json
import os
import pathlib
import pickle
import queue
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
import types
import uuid

import numpy as np

from ..errors import ParameterTypeError, SimulationError, ValidationError, describe
from . import schema
from .transport import check_endpoint, free_endpoints, open_session, zenoh

__all__ = ["Cluster", "shares", "simulate_distributed", "CLOCKS", "DEGRADED"]

#: The Zenoh runtime of each agent process (the ``ZENOH_RUNTIME`` variable, RON syntax,
#: unless the user's environment sets it): the receive, transmit, accept and network
#: tasks are handed over to the one application worker thread, so a process runs two
#: threads (its loop and Zenoh's) instead of seven; with many processes on a few cores
#: that costs less CPU per message (README, "Agents as separate processes").
AGENT_ZENOH_RUNTIME = (
    "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))"
)

#: The clocks of a distributed run.
CLOCKS = ("lockstep", "realtime")
#: Status of a run that lost an agent process and went on without it.
DEGRADED = "degraded"


def shares(n_agents: int, processes: int) -> np.ndarray:
    """The process hosting each agent: ``processes`` contiguous shares of near-equal size."""
    owner = np.zeros(n_agents, np.int64)
    for p, idx in enumerate(np.array_split(np.arange(n_agents), processes)):
        owner[idx] = p
    return owner


def _check_processes(processes, n_agents: int | None = None) -> int:
    if isinstance(processes, bool) or not isinstance(processes, (int, np.integer)) or processes < 1:
        raise ValidationError(describe("processes", "an integer >= 1", processes))
    if n_agents is not None and processes > n_agents:
        raise ValidationError(
            describe("processes", f"at most the number of agents, {n_agents}", processes)
        )
    return int(processes)


class _Compile:
    """An exchange that ends the run at once: compiles (or loads) the loop, steps nothing."""

    def __init__(self, n: int):
        self.modes = np.ones(n, np.int64)

    def at(self, k, ideal, comm, net) -> bool:
        return False


class Cluster:
    """``processes`` agent processes and this process as the recorder.

    Parameters
    ----------
    processes : int
        Number of agent processes.
    clock : {"lockstep", "realtime"}
    connect : sequence of str
        Further endpoints every process connects to (a Zenoh router, say).
    listen : str, optional
        The recorder's endpoint (``tcp/HOST:PORT``); default a free port on 127.0.0.1.
    fault_timeout : float, optional
        Real-time clock: an agent not heard from for this long [s] is dropped from its
        neighbours' sets; default ``5 T_c`` of each run (at least 0.1 s).
    lockstep_timeout : float
        Lock-step clock: how long [s] a process waits for a message before it drops
        the silent agent (an agent whose process is gone is dropped at once).
    ready_timeout : float
        How long [s] the processes may take to start and see each other.
    workdir : path, optional
        Where the jobs and the processes' parts and logs go (default: a temporary
        directory, removed on close).
    restart : int
        Real-time clock: an agent process that dies during a run is started again, up
        to ``restart`` times per process; the new process resumes its agents from
        their last published ideal states (the recorder holds them) and rejoins its
        neighbours' sets when its messages arrive; a time-switched graph's schedule
        goes on from the resume step (:func:`l1coord.sim.driver.topology_from_step`).
    """

    def __init__(
        self,
        processes: int,
        *,
        clock: str = "lockstep",
        connect=(),
        listen: str | None = None,
        fault_timeout: float | None = None,
        lockstep_timeout: float = 60.0,
        ready_timeout: float = 120.0,
        workdir=None,
        restart: int = 0,
    ):
        self.processes = _check_processes(processes)
        if clock not in CLOCKS:
            raise ValidationError(describe("clock", "'lockstep' or 'realtime'", clock))
        self.clock = clock
        self.connect = [check_endpoint(e, listen=False) for e in (connect or ())]
        self.listen = None if listen is None else check_endpoint(listen, listen=True)
        self.fault_timeout = fault_timeout
        self.lockstep_timeout = float(lockstep_timeout)
        self.ready_timeout = float(ready_timeout)
        if isinstance(restart, bool) or not isinstance(restart, (int, np.integer)) or restart < 0:
            raise ValidationError(describe("restart", "an integer >= 0", restart))
        self.restart = int(restart)
        self.restarts: dict[int, int] = {}
        self.last: dict = {}  # (run id, agent) -> the agent's last few ideal-state messages
        self._old: list = []
        self._own_dir = workdir is None
        self.workdir = pathlib.Path(workdir) if workdir else None
        self.base = "r" + uuid.uuid4().hex[:12]
        self.procs: list[subprocess.Popen] = []
        self.events: queue.Queue = queue.Queue()
        self.jobs = 0
        self.session = None
        self.seen: list = []
        self._lock = threading.Lock()
        self._logs: list = []
        self._readers: list = []

    # ------------------------------------------------------------------ processes
    def __enter__(self) -> Cluster:
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        """Open the recorder's session, start the agent processes, wait until all see
        each other."""
        zenoh()  # the optional package, before any process starts
        if self.workdir is None:
            self.workdir = pathlib.Path(tempfile.mkdtemp(prefix="l1coord-agents-"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        eps = free_endpoints(self.processes + (0 if self.listen else 1))
        workers = eps[: self.processes]
        mine = self.listen or eps[-1]
        self.endpoints = {"recorder": mine, **{f"agents-{p}": e for p, e in enumerate(workers)}}
        self.session = open_session([mine], workers + self.connect)
        self.session.declare_subscriber("l1coord/*/ideal/*", self._on_sample)
        self.session.declare_subscriber("l1coord/*/prepared/*", self._on_prepared)
        self._token = self.session.liveliness().declare_token(
            schema.alive_key(self.base, "recorder")
        )
        for p in range(self.processes):
            self.procs.append(self._spawn(p, workers[p], workers[:p] + [mine] + self.connect))
        ready = set()
        deadline = time.monotonic() + self.ready_timeout
        while len(ready) < self.processes:
            p, doc = self._next(deadline, "start")
            if doc is None or doc.get("event") != "ready":
                raise SimulationError(f"agent process {p} did not start: {self._why(p, doc)}")
            ready.add(p)

    def _spawn(self, p: int, listen: str, connect: list):
        """Start the agent process ``agents-p`` listening on ``listen``."""
        env = dict(os.environ)
        src = str(pathlib.Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
        # one Zenoh worker thread per agent process unless the user configured the runtime
        env.setdefault("ZENOH_RUNTIME", AGENT_ZENOH_RUNTIME)
        cfg = {
            "base": self.base,
            "listen": [listen],
            "connect": connect,
            "processes": self.processes,
            "clock": self.clock,
            "ready_timeout": self.ready_timeout,
            "parent": os.getpid(),
        }
        log = open(self.workdir / f"agents-{p}.log", "a")  # noqa: SIM115 (closed in close)
        self._logs.append(log)
        proc = subprocess.Popen(
            [sys.executable, "-m", "l1coord.distributed.worker", str(p), json.dumps(cfg)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
            env=env,
        )
        reader = threading.Thread(target=self._read, args=(p, proc), daemon=True)
        reader.start()
        self._readers.append(reader)
        return proc

    def _restart_path(self, run_id: str, p: int) -> pathlib.Path:
        """The job file of ``agents-p`` started again for the run ``run_id``."""
        return self.workdir / f"job-{run_id}-restart{p}.pkl"

    def _restart(self, p: int, job: dict, epoch: int, align: int):
        """Start ``agents-p`` again for the run of ``job``: its agents resume from the
        latest step, a multiple of ``align``, at which the recorder holds every one of
        their ideal states.  Returns the resume step, or ``None`` (nothing to resume
        from: the process stays dead)."""
        fw = job["framework"]
        hosted = np.flatnonzero(job["owner"] == p)
        run_id = job["run_id"]
        with self._lock:
            held = [{m.step: m for m in self.last.get((run_id, int(j)), ())} for j in hosted]
            others = {j: msgs[-1] for (r, j), msgs in self.last.items() if r == run_id and msgs}
        common = set.intersection(*(set(h) for h in held)) if held else set()
        steps = sorted(k for k in common if k % align == 0)
        if not steps:
            return None
        step = steps[-1]
        q0, p0 = np.array(fw.q0, float), np.array(fw.p0, float)
        for j, m in others.items():  # the others' last states (they are held, not stepped)
            q0[j], p0[j] = m.q, m.p
        for j, h in zip(hosted, held):
            q0[j], p0[j] = h[step].q, h[step].p
        seq = {int(j): int(h[step].seq) + 1 for j, h in zip(hosted, held)}
        resume = {"step": step, "q0": q0, "p0": p0, "seq": seq, "epoch": epoch}
        rpath = self._restart_path(run_id, p)
        with open(rpath, "wb") as fh:
            pickle.dump({**job, "resume": resume}, fh, protocol=pickle.HIGHEST_PROTOCOL)
        listen = free_endpoints(1)[0]
        others_eps = [e for name, e in self.endpoints.items() if name != f"agents-{p}"]
        self._old.append(self.procs[p])
        self.endpoints[f"agents-{p}"] = listen
        self.procs[p] = self._spawn(p, listen, others_eps + self.connect)
        self._pending_job[p] = json.dumps({"job": str(rpath)}) + "\n"
        return step

    def _exited(self, p: int) -> bool:
        """Whether ``agents-p`` has exited (its output just ended)."""
        try:
            self.procs[p].wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            return False
        return True

    def _read(self, p: int, proc) -> None:
        for line in proc.stdout:
            try:
                self.events.put((p, json.loads(line)))
            except ValueError:
                continue
        self.events.put((p, None))

    def _next(self, deadline: float | None, what: str):
        timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
        try:
            return self.events.get(timeout=timeout)
        except queue.Empty:
            raise SimulationError(f"the agent processes did not {what} in time") from None

    def _why(self, p: int, doc) -> str:
        if doc is not None and "message" in doc:
            return doc["message"]
        try:
            tail = (self.workdir / f"agents-{p}.log").read_text().strip().splitlines()[-1:]
        except OSError:
            tail = []
        return tail[0] if tail else "it exited"

    def _on_sample(self, sample) -> None:
        now = time.time_ns()
        try:
            msg = schema.unpack(bytes(sample.payload.to_bytes()))
        except Exception:
            return
        run = str(sample.key_expr).split("/")[1]
        with self._lock:
            self.seen.append((run, msg.agent, msg.kind, msg.seq, msg.step, msg.wall_ns, now))
            if msg.kind == schema.IDEAL:
                key = (run, msg.agent)
                if key not in self.last:
                    self.last[key] = collections.deque(maxlen=16)
                self.last[key].append(msg)

    def _on_prepared(self, sample) -> None:
        key = str(sample.key_expr).split("/")
        self.events.put((int(key[3]), {"event": "prepared", "run_id": key[1]}))

    def close(self) -> None:
        """Stop every agent process (end of input, then SIGTERM, then SIGKILL) and close
        the session; remove the work directory if it is this cluster's own."""
        for proc in self._old + self.procs:
            try:
                if proc.stdin:
                    proc.stdin.close()
            except OSError:
                pass
        deadline = time.monotonic() + 5.0
        for proc in self._old + self.procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.terminate()
        for proc in self._old + self.procs:
            try:
                proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for reader in self._readers:
            reader.join(timeout=2.0)
        for proc in self._old + self.procs:
            if proc.stdout:
                proc.stdout.close()
        for log in self._logs:
            log.close()
        if self.session is not None:
            try:
                self.session.close()
            except Exception:
                pass
            self.session = None
        if self._own_dir and self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)

    @property
    def next_run_id(self) -> str:
        """The run id of the next :meth:`Cluster.run` (``<base>-<count>``)."""
        return f"{self.base}-{self.jobs}"

    @property
    def pids(self) -> list[int]:
        """The agent processes' ids."""
        return [p.pid for p in self.procs]

    # ------------------------------------------------------------------ runs
    def run(self, framework, options: dict, owner=None, *, on_start=None):
        """Run ``framework`` with the agents spread over the processes.

        ``options`` are :func:`~l1coord.framework.simulate_framework`'s keywords;
        ``owner`` (N,) the process of each agent (``-1``: an agent outside l1coord that
        publishes its own ideal states); default :func:`shares`.  ``on_start(cluster)``
        is called once the processes have the job (lock-step) or once the run's
        wall-clock epoch is set (real-time; the run starts 0.2 s later).
        """
        from ..framework.core import Framework, _simulate_framework

        if not isinstance(framework, Framework):
            raise ParameterTypeError(describe("framework", "a Framework", framework))
        n = framework.n_agents
        _check_processes(self.processes, n)
        owner = shares(n, self.processes) if owner is None else np.asarray(owner, np.int64)
        if owner.shape != (n,) or owner.min() < -1 or owner.max() >= self.processes:
            raise ValidationError(
                describe("owner", f"{n} process indices in [-1, {self.processes})", owner)
            )
        opts = {k: v for k, v in options.items() if k not in ("progress", "throw")}
        throw = options.get("throw", True)
        # compile (or load) the loop here, so the processes load it from the disk cache
        _simulate_framework(framework, **opts, throw=False, exchange=_Compile(n))
        h = float(opts["h"])
        t_c = framework.comm.T_c if framework.comm and framework.comm.T_c else h
        fault = self.fault_timeout if self.fault_timeout is not None else max(0.1, 5 * t_c)
        run_id = self.next_run_id
        self.jobs += 1
        job = {
            "framework": framework,
            "options": opts,
            "run_id": run_id,
            "owner": owner,
            "clock": self.clock,
            "fault_timeout": fault,
            "lockstep_timeout": self.lockstep_timeout,
            "ready_timeout": self.ready_timeout,
        }
        path = self.workdir / f"job-{run_id}.pkl"
        with open(path, "wb") as fh:
            pickle.dump(job, fh, protocol=pickle.HIGHEST_PROTOCOL)
        line = json.dumps({"job": str(path)}) + "\n"
        t0 = time.perf_counter()
        hosts = [p for p in range(self.processes) if np.any(owner == p)]
        live = [p for p in hosts if self.procs[p].poll() is None]
        for p in live:
            try:
                self.procs[p].stdin.write(line)
                self.procs[p].stdin.flush()
            except OSError:
                live.remove(p)
        if on_start is not None and self.clock == "lockstep":
            on_start(self)
        parts, dead, errors, restarted = {}, [], [], []
        waiting = set(live)
        prepared: set[int] | None = set() if self.clock == "realtime" else None
        self._pending_job: dict[int, str] = {}
        epoch = None
        rec = int(opts.get("record_every", 1))
        align = int(np.lcm(rec, round(t_c / h)))
        while waiting:
            if prepared is not None and waiting <= prepared:
                # every process has its loop: the run starts at one epoch of the wall clock
                epoch = time.time_ns() + int(0.2e9)
                self.session.put(f"l1coord/{run_id}/start", struct.pack("<q", epoch))
                prepared = None
                if on_start is not None:
                    on_start(self)
            p, doc = self._next(None, "finish")
            if p not in waiting:
                continue
            if doc is not None and doc.get("event") == "prepared":
                if prepared is not None and doc["run_id"] == run_id:
                    prepared.add(p)
                continue
            if doc is not None and doc.get("event") == "ready" and p in self._pending_job:
                self.procs[p].stdin.write(self._pending_job.pop(p))
                self.procs[p].stdin.flush()
                continue
            if doc is None:
                if (
                    self.clock == "realtime"
                    and epoch is not None
                    and self.restarts.get(p, 0) < self.restart
                    and self._exited(p)
                ):
                    self.restarts[p] = self.restarts.get(p, 0) + 1
                    step = self._restart(p, job, epoch, align)
                    if step is not None:
                        restarted.append(
                            {
                                "event": "restarted",
                                "process": int(p),
                                "agents": np.flatnonzero(owner == p).tolist(),
                                "time": step * h,
                                "wall_s": time.perf_counter() - t0,
                            }
                        )
                        continue
                waiting.discard(p)
                dead.append(p)
            elif doc.get("event") == "done" and doc.get("job") in (
                str(path),
                str(self._restart_path(run_id, p)),
            ):
                with open(doc["part"], "rb") as fh:
                    parts[p] = pickle.load(fh)
                waiting.discard(p)
            elif doc.get("event") == "error":
                waiting.discard(p)
                errors.append(f"agent process {p}: {doc.get('message')}")
        wall = time.perf_counter() - t0
        if errors:
            raise SimulationError("; ".join(errors))
        dead += [p for p in hosts if p not in parts and p not in dead]
        if not parts:
            raise SimulationError("every agent process of the run died")
        # the last messages may still be on their way to the recorder
        expected = sum(pt["published"] for pt in parts.values())
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            with self._lock:
                if sum(s[0] == run_id and s[2] == schema.IDEAL for s in self.seen) >= expected:
                    break
            time.sleep(0.01)
        with self._lock:
            seen = [s for s in self.seen if s[0] == run_id]
            self.seen = [s for s in self.seen if s[0] != run_id]
        result = merge(framework, parts, owner, dead, seen, run_id, self, wall, restarted)
        if throw and result.status not in ("success", DEGRADED):
            raise SimulationError(result.message)
        return result


def _percentiles(ns: np.ndarray) -> dict:
    if ns.size == 0:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    ms = ns.astype(float) * 1e-6
    return {
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
    }


def merge(framework, parts: dict, owner, dead, seen, run_id, cluster, wall_s: float, restarted=()):
    """One :class:`~l1coord.framework.FrameworkResult` from the processes' parts (a
    restarted process's part from its resume step on; NaN before it)."""
    from ..framework.core import FrameworkResult
    from ..framework.network import network_stats
    from ..sim.result import Status

    n = framework.n_agents
    whole = [p for p in sorted(parts) if not parts[p].get("k0")]
    first = parts[whole[0] if whole else min(parts)]
    failing = [pt for pt in parts.values() if pt["status"] != "success"]
    n_t = min(pt["time"].shape[0] for pt in failing) if failing else first["time"].shape[0]
    time_ = min(failing, key=lambda pt: pt["time"].size)["time"] if failing else first["time"]
    signals = {}
    for name, arr in first["signals"].items():
        dims = first["dims"][name]
        if dims and dims[0] == "agent":
            full = np.full((n_t, n) + arr.shape[2:], np.nan)
            for pt in parts.values():
                off = int(pt.get("k0", 0)) // int(first["attrs"].get("record_every", 1))
                rows = pt["signals"][name][: max(0, n_t - off)]
                full[off : off + rows.shape[0], pt["hosted"]] = rows
            signals[name] = full
        else:
            signals[name] = arr[:n_t]
    counters = {}
    for name in ("SENT", "LOST", "EXPIRED", "STALE", "AGE_SUM", "AGE_N", "AGE_MAX"):
        dtype = float if name in ("AGE_SUM", "AGE_MAX") else np.int64
        full = np.zeros((n, n), dtype)
        for pt in parts.values():
            if name in pt["counters"]:
                full[pt["hosted"]] = pt["counters"][name]
        counters[name] = full.ravel()
    stats = network_stats(types.SimpleNamespace(**counters), n)
    events = [e for pt in parts.values() for e in pt["events"]] + list(restarted)
    for p in dead:
        events.append(
            {
                "event": "process died",
                "process": int(p),
                "agents": np.flatnonzero(owner == p).tolist(),
            }
        )
    lat = np.concatenate([pt["latency_ns"] for pt in parts.values()])
    rec = np.asarray([s[6] - s[5] for s in seen if s[2] == schema.IDEAL], np.int64)
    steps = [s[4] for s in seen if s[2] == schema.IDEAL]
    sim_span = (max(steps) - min(steps)) * float(first["attrs"]["h"]) if steps else 0.0
    gaps = sum(pt["gaps"] for pt in parts.values())
    dist = {
        "run_id": run_id,
        "processes": cluster.processes,
        "clock": cluster.clock,
        "owner": owner.tolist(),
        "endpoints": cluster.endpoints,
        "messages_published": int(sum(pt["published"] for pt in parts.values())),
        "messages_seen_by_recorder": int(rec.size),
        "message_rate_per_s": float(rec.size / wall_s) if wall_s > 0 else float("nan"),
        "simulated_span_s": sim_span,
        "latency_at_agents": _percentiles(lat),
        "latency_at_recorder": _percentiles(rec),
        "transport_gaps_per_sender": gaps.tolist(),
        "transport_gaps_per_process": {str(p): pt["gaps"].tolist() for p, pt in parts.items()},
        "received_per_process": {str(p): pt["received"].tolist() for p, pt in parts.items()},
        "model_drops_per_link": (stats["lost"] + stats["expired"]).tolist(),
        "age_of_information_s": {"mean": stats["mean_age_total"], "max": stats["max_age_total"]},
        "max_lag_s": {str(p): pt["max_lag_s"] for p, pt in parts.items()},
        "max_lag_s_any": float(max(pt["max_lag_s"] for pt in parts.values())),
        "cpu_s": {str(p): pt["cpu_s"] for p, pt in parts.items()},
        "loop_cpu_s": {str(p): pt["loop_cpu_s"] for p, pt in parts.items()},
        "wall_s": wall_s,
        "events": events,
        "dead_processes": [int(p) for p in dead],
    }
    status, message = Status.SUCCESS, ""
    if failing:
        worst = min(failing, key=lambda pt: pt["time"].size)
        status, message = Status(worst["status"]), worst["message"]
    elif dead or any(e["event"] == "dropped" for e in events):
        status = DEGRADED
        lost = sorted(
            {a for e in events for a in ([e["agent"]] if "agent" in e else e.get("agents", []))}
        )
        message = f"agents {lost} were lost during the run and dropped from their neighbours' sets"
    # agents whose process died: lost from the time their neighbours dropped them (the
    # recorder's last message from them if no neighbour did); their rows stay NaN
    h = float(first["attrs"]["h"])
    alive = np.zeros(n, bool)
    for pt in parts.values():
        alive[pt["hosted"]] = True
    dropped_at = np.full(n, np.nan)
    for a in np.flatnonzero(~alive):
        times = [e["time"] for e in events if e["event"] == "dropped" and e["agent"] == a]
        last = [s[4] for s in seen if s[1] == a and s[2] == schema.IDEAL]
        if times:
            dropped_at[a] = min(times)
        elif last:
            dropped_at[a] = max(last) * h
        else:
            dropped_at[a] = 0.0
    dist["dropped_at"] = {str(a): float(dropped_at[a]) for a in np.flatnonzero(~alive)}
    attrs = dict(first["attrs"])
    attrs["alive"] = alive
    attrs["dropped_at"] = dropped_at
    attrs["network"] = stats
    attrs["distributed"] = dist
    attrs["timing"] = {
        "compile_s": max(pt["attrs"]["timing"]["compile_s"] for pt in parts.values()),
        "simulate_s": wall_s,
    }
    return FrameworkResult(
        time=time_[:n_t],
        signals=signals,
        dims=first["dims"],
        status=status,
        message=message,
        attrs=attrs,
    )


def simulate_distributed(
    framework,
    *,
    t_final: float,
    h: float,
    processes: int,
    clock: str = "lockstep",
    record_every: int = 1,
    ideal_method: str = "rk4",
    divergence_bound: float = 1e6,
    input_delay: float | None = None,
    throw: bool = True,
    connect=(),
    listen: str | None = None,
    fault_timeout: float | None = None,
    lockstep_timeout: float = 60.0,
    owner=None,
    restart: int = 0,
):
    """Run ``framework`` with its agents in ``processes`` separate OS processes.

    Each process steps a contiguous share of the agents (their plants, trackers and
    ideal agents) with the framework's compiled loop and exchanges ideal states with
    the others over Zenoh (:mod:`l1coord.distributed`); this process records.  With
    ``clock="lockstep"`` the result equals :func:`~l1coord.framework.simulate_framework`'s
    with the same communication model (no loss in the transport; the model's own
    delay, loss and jitter are applied as in process).

    Returns the :class:`~l1coord.framework.FrameworkResult`, with the run's
    statistics in ``attrs["distributed"]``; a run that lost an agent process ends
    with status ``"degraded"``.  ``restart`` (real-time clock): how many times a dead
    agent process is started again (see :class:`Cluster`).
    """
    n = framework.n_agents if hasattr(framework, "n_agents") else None
    _check_processes(processes, n)
    options = {
        "t_final": t_final,
        "h": h,
        "record_every": record_every,
        "ideal_method": ideal_method,
        "divergence_bound": divergence_bound,
        "input_delay": input_delay,
        "throw": throw,
    }
    with Cluster(
        processes,
        clock=clock,
        connect=connect,
        listen=listen,
        fault_timeout=fault_timeout,
        lockstep_timeout=lockstep_timeout,
        restart=restart,
    ) as cluster:
        return cluster.run(framework, options, owner)
