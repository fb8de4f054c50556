"""One agent process of a distributed run (``python -m l1coord.distributed.worker``).

The process opens its Zenoh session (:mod:`l1coord.distributed.transport`),
declares its liveliness token and reports ``ready`` on standard output once it sees
every other process of the run.  On the lock-step clock it subscribes to every run's
ideal states from the start; on the real-time clock each run subscribes to the ideal
states its agents use (the in-neighbours of its agents under a fixed or switching
graph, every agent under a proximity law) and to the run's stop key.  It then
reads jobs, one JSON line each, from standard input: a job names a pickled
framework run and which agents this process hosts.  It runs the framework's compiled
loop on its agents (``l1coord.framework.core._simulate_framework`` with an
:class:`Exchange`), writes its part of the recording and reports ``done``.  The end
of standard input (the launcher closed it, or died) ends the process; so does the
launcher's death (``PR_SET_PDEATHSIG`` on Linux).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import signal
import struct
import sys
import threading
import time

import numpy as np

from . import schema

__all__ = ["Exchange", "Inbox", "main"]

# host modes of CommState.HOST (see l1coord.framework.network.CommState)
HOSTED, VIA_HISTORY, VIA_HELD, DROPPED = 1, 0, 2, 3


class Inbox:
    """Every message this process receives, by run id, filled by Zenoh's thread."""

    def __init__(self):
        self.cond = threading.Condition()
        self.runs: dict[str, list] = {}
        self.alive: set[str] = set()
        self.starts: dict[str, int] = {}

    def on_sample(self, sample) -> None:
        now = time.time_ns()
        key = str(sample.key_expr).split("/")
        try:
            msg = schema.unpack(bytes(sample.payload.to_bytes()))
        except Exception:  # a malformed message of a foreign writer: ignored
            return
        with self.cond:
            self.runs.setdefault(key[1], []).append((msg, now))
            self.cond.notify_all()

    def on_start(self, sample) -> None:
        run_id = str(sample.key_expr).split("/")[1]
        with self.cond:
            self.starts[run_id] = struct.unpack("<q", bytes(sample.payload.to_bytes()))[0]
            self.cond.notify_all()

    def on_alive(self, sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self.cond:
            if str(sample.kind).endswith("DELETE"):
                self.alive.discard(name)
            else:
                self.alive.add(name)
            self.cond.notify_all()

    def take(self, run_id: str) -> list:
        """The messages of ``run_id`` received since the last call (lock held)."""
        return self.runs.pop(run_id, [])


def _sources(framework, hosted, h: float, options: dict):
    """The agents whose ideal states the ``hosted`` agents use: their in-neighbours
    (not hosted) over every graph of a fixed or switching topology; ``None`` under a
    proximity law (every agent may come in range)."""
    from ..sim.driver import topology_segments

    n_steps = max(1, round(float(options["t_final"]) / h))
    segments = topology_segments(framework.law, framework.topology, n_steps, h)
    if any(csr is None for _, _, csr in segments):
        return None
    used = set()
    for _, _, (indptr, indices, _w) in segments:
        for i in hosted:
            used.update(int(j) for j in indices[indptr[i] : indptr[i + 1]])
    return np.array(sorted(used - {int(i) for i in hosted}), np.int64)


class Exchange:
    """The exchange of one process in one run (the ``exchange`` of the framework loop).

    Lock-step clock: before the steps from broadcast step ``k`` the process publishes
    its agents that broadcast at ``k`` and waits for the message of step ``k`` of every
    other agent that broadcasts at ``k``; the state goes into the network's history
    ring (``HIST``), and the loop delivers it on each link by the communication model,
    as the in-process loop does.  An agent whose process disappears (its liveliness
    token is deleted) or that is not heard from within ``lockstep_timeout`` seconds is
    dropped.

    Real-time clock: the process subscribes to the ideal states its agents use
    (``_sources``) and to the run's stop key; step ``k`` starts at wall time
    ``epoch + k h``; the messages
    received by then are delivered on each link into the held message (``HS``,
    ``HX``) after the model's loss and delay; an agent not heard from for
    ``fault_timeout`` seconds is dropped (and rejoins when heard again).
    """

    def __init__(self, job: dict, me: int, session, inbox: Inbox):
        fw = job["framework"]
        self.run_id = job["run_id"]
        self.owner = np.asarray(job["owner"], np.int64)
        self.me = me
        self.clock = job["clock"]
        self.n = fw.n_agents
        self.dim = fw.dim
        self.h = float(job["options"]["h"])
        self.comm_model = fw.comm
        self.fault_timeout = float(job["fault_timeout"])
        self.lockstep_timeout = float(job["lockstep_timeout"])
        self.epoch = time.time()
        self.started = False
        self.ready_timeout = float(job["ready_timeout"])
        self.hosted = np.flatnonzero(self.owner == me)
        self.remote = np.flatnonzero(self.owner != me)
        remote_mode = VIA_HISTORY if self.clock == "lockstep" else VIA_HELD
        self.modes = np.where(self.owner == me, HOSTED, remote_mode).astype(np.int64)
        self.inbox = inbox
        self.session = session
        z = _zenoh()
        cc = z.CongestionControl.BLOCK if self.clock == "lockstep" else z.CongestionControl.DROP
        self.pubs = {
            int(j): session.declare_publisher(
                schema.ideal_key(self.run_id, int(j)), congestion_control=cc, express=True
            )
            for j in self.hosted
        }
        self.seq = dict.fromkeys(self.pubs, 0)
        self.subs = []
        if self.clock == "realtime":
            # only the messages this process's agents use travel to it
            self.remote = _sources(fw, self.hosted, self.h, job["options"])
            if self.remote is None:
                self.remote = np.flatnonzero(self.owner != me)
                keys = [schema.ideal_keys(self.run_id)]
            else:
                keys = [schema.ideal_key(self.run_id, int(j)) for j in self.remote]
            self.subs = [session.declare_subscriber(key, inbox.on_sample) for key in keys]
        self.n_ideal = 0
        self.have: dict[tuple[int, int], tuple] = {}
        self.pending: list = []
        self.stop_step: int | None = None
        self.last_heard = dict.fromkeys((int(j) for j in self.remote), time.time())
        self.last_seq: dict[int, int] = {}
        self.events: list[dict] = []
        self.latency_ns: list[int] = []
        self.latency_from: list[int] = []
        self.received = np.zeros(self.n, np.int64)
        self.gaps = np.zeros(self.n, np.int64)
        self.max_lag = 0.0
        self.last_step = 0
        self.comm = None
        self._due: list = []
        self._ge_step = None  # per link: the last step of its channel's state in GE
        # a restarted process: its loop's step 0 is the run's step k0
        resume = job.get("resume")
        self.k0 = int(resume["step"]) if resume else 0
        if resume:
            self.seq.update(
                {int(j): int(v) for j, v in resume["seq"].items() if int(j) in self.seq}
            )
            self.epoch = resume["epoch"] * 1e-9
            self.started = True
            self.last_heard = dict.fromkeys(self.last_heard, time.time())

    # ------------------------------------------------------------------ helpers
    def _ticks(self, j: int, k: int, comm) -> bool:
        o = int(comm.off[j])
        return k >= o and (k - o) % comm.n_c == 0

    def publish(self, j: int, k: int, q, p, kind: int = schema.IDEAL) -> None:
        k += self.k0
        data = schema.pack(j, self.seq[j], k, k * self.h, q, p, time.time_ns(), kind=kind)
        self.seq[j] += 1
        self.n_ideal += kind == schema.IDEAL
        self.pubs[j].put(data)

    def stop(self, k: int) -> None:
        """Tell every other process that this run ended at step ``k`` (on each hosted
        agent's key, and on the run's stop key for the real-time clock's processes)."""
        for j in self.pubs:
            self.publish(j, k, (), (), kind=schema.STOP)
        if self.pubs and self.clock == "realtime":  # lock-step processes read every key
            j = next(iter(self.pubs))
            data = schema.pack(
                j, self.seq[j], k + self.k0, 0.0, (), (), time.time_ns(), kind=schema.STOP
            )
            self.session.put(schema.stop_key(self.run_id), data)

    def _drain(self) -> None:
        """File the run's new messages (lock held)."""
        for msg, now in self.inbox.take(self.run_id):
            j = msg.agent
            if msg.kind == schema.STOP:
                self.stop_step = msg.step if self.stop_step is None else self.stop_step
                continue
            if not 0 <= j < self.n or self.owner[j] == self.me or msg.q.size != self.dim:
                continue
            self.received[j] += 1
            prev = self.last_seq.get(j)
            if prev is not None and msg.seq > prev + 1:
                self.gaps[j] += msg.seq - prev - 1
            self.last_seq[j] = max(msg.seq, prev if prev is not None else -1)
            self.latency_ns.append(now - msg.wall_ns)
            self.latency_from.append(j)
            self.last_heard[j] = now * 1e-9
            if self.clock == "lockstep":
                self.have[(j, msg.step)] = (msg.q, msg.p)
            elif msg.step >= self.k0:  # in this loop's steps (a restarted process's from k0)
                self.pending.append(msg._replace(step=msg.step - self.k0))

    def _loss_probability(self, comm, lk: int, j: int, step: int) -> float:
        """The loss probability of sender ``j``'s message of the run's step ``step`` on
        link ``lk``: the Bernoulli ``p_loss``, or the Gilbert-Elliott channel's in its
        state at that message.  The link's channel starts good and makes one transition
        per broadcast of ``j`` (drawn from the model's counters, as in one process),
        whichever messages the transport delivers; a message older than the last one
        handled on the link gets the state replayed from the start."""
        from ..framework.network import _draw

        if comm.loss == 1:
            return comm.p_loss
        if self._ge_step is None:
            self._ge_step = np.full(self.n * self.n, -1, np.int64)
        last, state = int(self._ge_step[lk]), int(comm.GE[lk])
        if step <= last:
            last, state = -1, 0
        o, n_c = int(comm.off[j]), int(comm.n_c)
        first = max(o, last + 1)
        first += (o - first) % n_c  # j's first broadcast step after `last`
        for m in range(first, step + 1, n_c):
            u = _draw(comm.LB[1, lk], m)
            if state == 0:
                if u < comm.p_gb:
                    state = 1
            elif u < comm.p_bg:
                state = 0
        if step > int(self._ge_step[lk]):
            comm.GE[lk] = state
            self._ge_step[lk] = step
        return comm.p_bad if state == 1 else comm.p_good

    def _links_from(self, j: int, comm, net):
        """The hosted receivers ``i`` of sender ``j`` (every agent for a proximity law)."""
        for i in self.hosted:
            i = int(i)
            if i == j:
                continue
            if comm.radius > 0.0 or j in net.indices[net.indptr[i] : net.indptr[i + 1]]:
                yield i

    def drop(self, agents, k: int, reason: str) -> None:
        comm = self.comm
        for j in agents:
            j = int(j)
            if self.modes[j] == DROPPED:
                continue
            self.modes[j] = DROPPED
            comm.HOST[j] = DROPPED
            for i in range(self.n):
                lk = i * self.n + j
                comm.HS[lk] = -1
                comm.ARR[:, lk] = -1
            self.events.append(
                {
                    "event": "dropped",
                    "agent": j,
                    "time": (k + self.k0) * self.h,
                    "by": self.me,
                    "why": reason,
                }
            )

    def _rejoin(self, j: int, k: int) -> None:
        self.modes[j] = VIA_HELD
        self.comm.HOST[j] = VIA_HELD
        self.events.append(
            {"event": "rejoined", "agent": j, "time": (k + self.k0) * self.h, "by": self.me}
        )

    # ------------------------------------------------------------------ the loop's call
    def at(self, k: int, ideal, comm, net) -> bool:
        self.comm = comm
        self.last_step = k
        if self.clock == "realtime" and not self.started:
            self._wait_start()
        if self.clock == "realtime":
            lag = time.time() - (self.epoch + (k + self.k0) * self.h)
            if lag < 0.0:
                time.sleep(-lag)
            else:
                self.max_lag = max(self.max_lag, lag)
        for j in self.pubs:
            if self._ticks(j, k, comm):
                self.publish(j, k, ideal.Q[j], ideal.P[j])
        if self.clock == "lockstep":
            return self._lockstep(k, comm)
        return self._realtime(k, comm, net)

    def _wait_start(self) -> None:
        """Report this process's loop ready and wait for the run's wall-clock epoch."""
        self.session.put(f"l1coord/{self.run_id}/prepared/{self.me}", b"")
        deadline = time.monotonic() + self.ready_timeout
        with self.inbox.cond:
            while self.run_id not in self.inbox.starts and time.monotonic() < deadline:
                self.inbox.cond.wait(0.05)
            epoch = self.inbox.starts.pop(self.run_id, None)
        if epoch is None:
            raise RuntimeError("the recorder did not start the run")
        self.epoch = epoch * 1e-9
        self.last_heard = dict.fromkeys(self.last_heard, self.epoch)
        self.started = True

    def _lockstep(self, k: int, comm) -> bool:
        nb = comm.HIST.shape[0]
        need = [int(j) for j in self.remote if self.modes[j] == VIA_HISTORY]
        need = [j for j in need if self._ticks(j, k, comm)]
        deadline = time.monotonic() + self.lockstep_timeout
        cond = self.inbox.cond
        with cond:
            for j in need:
                while True:
                    self._drain()
                    if (j, k) in self.have or self.stop_step is not None:
                        break
                    if self.modes[j] == DROPPED:
                        break
                    proc = f"agents-{int(self.owner[j])}"
                    if self.owner[j] >= 0 and proc not in self.inbox.alive:
                        self.drop(np.flatnonzero(self.owner == self.owner[j]), k, "process gone")
                        break
                    if time.monotonic() > deadline:
                        self.drop([j], k, f"silent for {self.lockstep_timeout:g} s")
                        break
                    cond.wait(0.02)
            if self.stop_step is not None:
                return False
        for j in need:
            got = self.have.pop((j, k), None)
            if got is None:
                continue
            comm.HIST[k % nb, : self.dim, j] = got[0]
            comm.HIST[k % nb, self.dim :, j] = got[1]
        return True

    def _realtime(self, k: int, comm, net) -> bool:
        from ..framework.network import _draw

        n, d = self.n, self.dim
        with self.inbox.cond:
            self._drain()
        model = self.comm_model
        tau = 0.0 if model is None else model.tau
        bound = 0.0 if model is None else model.delay_bound
        keep = []
        for msg in self.pending:
            j = msg.agent
            if self.modes[j] == DROPPED:
                self._rejoin(j, k)  # heard again: a restarted agent
            for i in self._links_from(j, comm, net):
                lk = i * n + j
                comm.SENT[lk] += 1
                step = msg.step + self.k0  # the model's draws by the run's step
                p_loss = self._loss_probability(comm, lk, j, step)
                if p_loss > 0.0 and _draw(comm.LB[0, lk], step) < p_loss:
                    comm.LOST[lk] += 1
                    continue
                delay = tau
                if comm.jitter == 1:
                    delay += comm.scale * _draw(comm.LB[2, lk], step)
                elif comm.jitter == 2:
                    delay -= comm.scale * math.log(_draw(comm.LB[2, lk], step))
                if delay > bound + 1e-12:
                    comm.EXPIRED[lk] += 1
                    continue
                due = msg.step + max(0, int(math.ceil(delay / self.h - 1e-9)))
                keep.append((due, lk, msg))
        self.pending = []
        later = []
        for due, lk, msg in keep + self._due:
            if due > k:
                later.append((due, lk, msg))
            elif msg.step > comm.HS[lk]:
                comm.HS[lk] = msg.step
                comm.HX[:d, lk] = msg.q
                comm.HX[d:, lk] = msg.p
            else:
                comm.STALE[lk] += 1
        self._due = later
        now = time.time()
        silent = [
            int(j)
            for j in self.remote
            if self.modes[j] != DROPPED
            and now - max(self.last_heard[int(j)], self.epoch) > self.fault_timeout
        ]
        if silent:
            self.drop(silent, k, f"silent for more than {self.fault_timeout:g} s")
        return self.stop_step is None

    def part(self, result, cpu_s: float, wall_s: float) -> dict:
        """This process's share of the run, for the recorder."""
        comm = self.comm
        hosted = self.hosted
        signals = {}
        for name, arr in result.signals.items():
            dims = result.dims[name]
            signals[name] = arr[:, hosted] if dims and dims[0] == "agent" else arr
        counters = {}
        if comm is not None:
            for name in ("SENT", "LOST", "EXPIRED", "STALE", "AGE_SUM", "AGE_N", "AGE_MAX"):
                counters[name] = np.asarray(getattr(comm, name)).reshape(self.n, self.n)[hosted]
        attrs = {k: v for k, v in result.attrs.items() if k != "network"}
        return {
            "process": self.me,
            "k0": self.k0,
            "hosted": hosted,
            "time": result.time,
            "signals": signals,
            "dims": dict(result.dims),
            "status": str(result.status),
            "message": result.message,
            "attrs": attrs,
            "counters": counters,
            "events": self.events,
            "latency_ns": np.asarray(self.latency_ns, np.int64),
            "latency_from": np.asarray(self.latency_from, np.int64),
            "received": self.received,
            "gaps": self.gaps,
            "published": int(self.n_ideal),
            "max_lag_s": self.max_lag,
            "cpu_s": cpu_s,
            "wall_s": wall_s,
        }


def _zenoh():
    from .transport import zenoh

    return zenoh()


def _die_with_parent() -> None:
    """Ask Linux to send SIGTERM to this process when its parent dies."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _say(doc: dict) -> None:
    sys.stdout.write(json.dumps(doc) + "\n")
    sys.stdout.flush()


def run_job(job: dict, me: int, session, inbox: Inbox) -> dict:
    """Run this process's agents of one job and return its part (see :class:`Exchange`)."""
    from ..framework.core import _simulate_framework

    exchange = Exchange(job, me, session, inbox)
    options = dict(job["options"], throw=False, progress=None)
    framework = job["framework"]
    resume = job.get("resume")
    if resume:  # from the last published ideal states, the real agents there too
        from ..cooperative.ideal import _leader_at_py
        from ..sim.driver import topology_from_step

        # the virtual leader's closed-form trajectory at the resume time, and the graph
        # schedule from the resume step on
        leader = _leader_at_py(framework.leader, exchange.k0 * exchange.h, framework.dim)
        topology = topology_from_step(framework.topology, exchange.k0, exchange.h)
        framework = dataclasses.replace(
            framework, q0=resume["q0"], p0=resume["p0"], x0=None, leader=leader, topology=topology
        )
        n_left = round(options["t_final"] / options["h"]) - exchange.k0
        options["t_final"] = n_left * options["h"]
    cpu0, wall0, loop0 = time.process_time(), time.perf_counter(), time.thread_time()
    result = _simulate_framework(framework, exchange=exchange, **options)
    if result.status != "success":
        exchange.stop(exchange.last_step)
    part = exchange.part(result, time.process_time() - cpu0, time.perf_counter() - wall0)
    part["loop_cpu_s"] = time.thread_time() - loop0
    for ent in [*exchange.pubs.values(), *exchange.subs]:
        ent.undeclare()
    return part


def main(argv: list[str] | None = None) -> int:
    """``worker INDEX CONFIG_JSON``: the process ``agents-INDEX`` of a run."""
    argv = sys.argv[1:] if argv is None else argv
    me = int(argv[0])
    cfg = json.loads(argv[1])
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the launcher stops the processes
    if os.getppid() != cfg["parent"]:
        return 1  # the launcher died before this process armed its death signal
    from .transport import open_session

    session = open_session(cfg["listen"], cfg["connect"])
    inbox = Inbox()
    base = cfg["base"]
    if cfg.get("clock", "lockstep") == "lockstep":
        session.declare_subscriber(schema.ideal_keys("*"), inbox.on_sample)
    else:  # each run subscribes to the states it uses (Exchange)
        session.declare_subscriber(schema.stop_key("*"), inbox.on_sample)
    session.declare_subscriber("l1coord/*/start", inbox.on_start)
    session.liveliness().declare_subscriber(
        schema.alive_key(base, "*"), inbox.on_alive, history=True
    )
    token = session.liveliness().declare_token(schema.alive_key(base, f"agents-{me}"))
    names = {f"agents-{p}" for p in range(cfg["processes"])} | {"recorder"}
    deadline = time.monotonic() + cfg["ready_timeout"]
    with inbox.cond:
        while not names <= inbox.alive and time.monotonic() < deadline:
            inbox.cond.wait(0.05)
    if not names <= inbox.alive:
        _say({"event": "error", "message": "the other processes of the run did not appear"})
        return 1
    _say({"event": "ready", "pid": os.getpid()})
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        req = json.loads(line)
        try:
            with open(req["job"], "rb") as fh:
                job = pickle.load(fh)
            part = run_job(job, me, session, inbox)
            path = f"{req['job']}.part{me}"
            with open(path + ".tmp", "wb") as fh:
                pickle.dump(part, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(path + ".tmp", path)
            _say({"event": "done", "job": req["job"], "part": path})
        except Exception as exc:  # reported to the launcher, which raises it
            _say(
                {"event": "error", "job": req.get("job"), "message": f"{type(exc).__name__}: {exc}"}
            )
    token.undeclare()
    session.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.flush()
    os._exit(main())
