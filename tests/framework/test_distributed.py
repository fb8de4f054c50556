"""The framework with its agents in separate processes over Zenoh (l1coord.distributed).

Processes are expensive: each test that starts them checks several properties.  Every
endpoint is on 127.0.0.1 with a port the OS chose; no test leaves a process behind.
"""

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("zenoh")

from l1coord import scenarios  # noqa: E402
from l1coord.distributed import Cluster, schema, shares  # noqa: E402
from l1coord.distributed.scenario import probe, run_scenario  # noqa: E402
from l1coord.errors import ValidationError  # noqa: E402
from l1coord.framework import simulate_framework  # noqa: E402
from l1coord.graphs import FixedTopology, SwitchingTopology  # noqa: E402

SMALL = {"n_agents": 4, "t_final": 0.02, "T_c": 0.005, "tau": 0.005, "record_dt": 0.001}


def _framework(sid, **extra):
    spec = scenarios.get(sid).replace(**{**SMALL, **extra})
    return probe(spec, None)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not a survivor
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_schema_round_trip_and_refusals():
    data = schema.pack(7, 3, 120, 0.012, [1.0, -2.0], [0.5, 0.25], wall_ns=123)
    assert len(data) == schema.HEADER.size + 4 * 8 == 72
    m = schema.unpack(data)
    assert (m.kind, m.agent, m.seq, m.step, m.wall_ns, m.t) == (schema.IDEAL, 7, 3, 120, 123, 0.012)
    assert m.q.tolist() == [1.0, -2.0] and m.p.tolist() == [0.5, 0.25]
    stop = schema.unpack(schema.pack(1, 0, 5, 0.0, (), (), wall_ns=0, kind=schema.STOP))
    assert stop.kind == schema.STOP and stop.q.size == 0
    with pytest.raises(ValidationError, match="version"):
        schema.unpack(bytes([2]) + data[1:])
    with pytest.raises(ValidationError, match="bytes"):
        schema.unpack(data[:-8])
    assert schema.ideal_key("r1-0", 3) == "l1coord/r1-0/ideal/3"
    with pytest.raises(ValidationError, match="run_id"):
        schema.check_run_id("a/b")
    assert shares(5, 2).tolist() == [0, 0, 0, 1, 1]


def test_lockstep_equals_in_process_with_1_2_and_4_processes():
    runs = [_framework("ch7-consensus"), _framework("ch6-flocking-switching")]
    refs = [simulate_framework(fw, **opts) for fw, opts in runs]
    with Cluster(4, clock="lockstep", lockstep_timeout=120) as cluster:
        pids = cluster.pids
        for (fw, opts), ref in zip(runs, refs):
            n = fw.n_agents
            for p in (1, 2, 4):
                res = cluster.run(fw, opts, owner=shares(n, p))
                assert res.status == "success", res.message
                for key in ("q_ideal", "p_ideal", "x", "u", "y_star", "sigma_hat"):
                    a, b = res.signals[key], ref.signals[key]
                    assert a.shape == b.shape and np.all(np.isfinite(a))
                    assert np.max(np.abs(a - b)) <= 1e-9, (key, p)
                np.testing.assert_array_equal(res.time, ref.time)
                for key in ("sent", "lost", "delivered", "stale"):
                    np.testing.assert_array_equal(
                        res.attrs["network"][key], ref.attrs["network"][key]
                    )
                assert res.attrs["network"]["mean_age_total"] == pytest.approx(
                    ref.attrs["network"]["mean_age_total"], rel=1e-12
                )
                d = res.attrs["distributed"]
                ticks = round(opts["t_final"] / fw.comm.T_c) + 1
                # every agent published once per broadcast period, and nothing was lost
                assert d["messages_published"] == n * ticks
                assert d["messages_seen_by_recorder"] == n * ticks
                assert sum(d["transport_gaps_per_sender"]) == 0 and d["events"] == []
                assert np.sum(d["model_drops_per_link"]) == 0
                assert d["age_of_information_s"]["mean"] == res.attrs["network"]["mean_age_total"]
                lat = d["latency_at_agents"]
                assert (p == 1 and np.isnan(lat["p50_ms"])) or 0 < lat["p50_ms"] <= lat["p99_ms"]
    # the cluster stopped its processes
    assert not [pid for pid in pids if _alive(pid)]


def test_realtime_scenario_survives_a_killed_process():
    params = {**SMALL, "n_agents": 6, "t_final": 1.5, "T_c": 0.01, "tau": 0.0, "T_s": 1e-3}
    spec = scenarios.get("ch7-consensus").replace(**params)
    killed = {}

    def kill_one(cluster, index):
        if index:
            return  # the later trackers' runs start without the dead process

        def later():
            time.sleep(0.6)  # the run starts 0.2 s after the epoch is set: 0.4 s into it
            killed["at"] = time.time()
            os.kill(cluster.pids[2], signal.SIGKILL)

        threading.Thread(target=later, daemon=True).start()

    # a timeout of 30 T_c: on a loaded machine a live process can stall for a few T_c
    with Cluster(3, clock="realtime", fault_timeout=0.3) as cluster:
        pids = cluster.pids
        outcome, results = run_scenario(spec, None, cluster, on_start=kill_one)
    res = results[0]
    d = res.attrs["distributed"]
    assert res.status == "degraded" and "dropped" in res.message
    lost = {4, 5}  # process 2 of 3 hosts agents 4 and 5
    drops = [e for e in d["events"] if e["event"] == "dropped" and e["agent"] in lost]
    assert {(e["agent"], e["by"]) for e in drops} == {(a, b) for a in lost for b in (0, 1)}
    assert d["dead_processes"] == [2]
    assert not [e for e in d["events"] if e["event"] == "rejoined" and e["agent"] in lost]
    # a live agent dropped during a stall was heard again and rejoined
    for e in d["events"]:
        if e["event"] == "dropped" and e["agent"] not in lost and e["time"] < 0.6:
            assert any(
                r["event"] == "rejoined" and r["agent"] == e["agent"] and r["by"] == e["by"]
                for r in d["events"]
            ), e
    # each lost agent is recorded as dropped at its neighbours' first drop
    t_drop = {a: min(e["time"] for e in drops if e["agent"] == a) for a in lost}
    assert d["dropped_at"] == {str(a): t for a, t in t_drop.items()}
    assert res.attrs["alive"].tolist() == [True] * 4 + [False] * 2
    assert all(0.3 < t < 1.3 for t in t_drop.values())  # killed 0.4 s in, noticed 0.3 s later
    # the remaining agents ran to the end, finite, tracking their ideal agents; the lost
    # agents' rows hold no data
    keep = [0, 1, 2, 3]
    assert np.all(np.isfinite(res.signals["x"][:, keep]))
    err = np.linalg.norm(res.signals["q"][:, keep] - res.signals["q_ideal"][:, keep], axis=-1)
    assert err.max() < 0.05
    assert np.all(np.isnan(res.signals["x"][:, sorted(lost)]))
    assert np.all(np.isnan(outcome.dataset["q"].values[:, :, sorted(lost)]))
    # every tracker's run lost the same agents; the scenario's metrics cover the others
    assert [r.status for r in results] == ["degraded"] * len(results)
    m = outcome.metrics
    assert outcome.status == "degraded" and m["metrics_cover_agents"] == keep
    assert set(m["lost_agents"]["l1"]) == {"4", "5"}
    from l1coord.metrics.coordination import consensus_disagreement

    q_l1 = outcome.dataset["q"].sel(tracker="l1").values
    final = consensus_disagreement(q_l1[-1:, keep])[-1]
    assert m["coordination"]["l1"]["position_disagreement"] == pytest.approx(final, rel=1e-12)
    for block in ("coordination", "coordination_deviation_from_ideal"):
        for tracker in m[block].values():
            assert all(np.isfinite(v) for v in tracker.values()), block
    assert np.isfinite(m["tracking"]["l1"]["final_tracking_error"])
    # within the scenario's checks on the L1 agents (the ideal network's convergence
    # needs a longer horizon than this run's)
    l1 = [c for c in spec.checks(outcome) if c[0].startswith("L1")]
    assert len(l1) >= 2 and all(c[2] for c in l1), l1
    # the wall clock paced the run: it took about t_final, and the lag is reported
    assert params["t_final"] * 0.9 < d["wall_s"]
    assert 0.0 <= d["max_lag_s_any"] < 1.0
    # on the real-time clock a process receives the ideal states of its agents'
    # in-neighbours on the graph, and only those
    fw, _ = probe(spec, None)
    indptr, indices, _ = fw.topology.csr()
    owner = np.asarray(d["owner"])
    for proc, received in d["received_per_process"].items():
        hosted = np.flatnonzero(owner == int(proc))
        used = {int(j) for i in hosted for j in indices[indptr[i] : indptr[i + 1]]}
        used -= {int(i) for i in hosted}
        assert {j for j, c in enumerate(received) if c > 0} == used, (proc, received, used)
    assert not [pid for pid in pids if _alive(pid)]


def test_realtime_killed_process_restarts_and_rejoins():
    # record at T_c: every broadcast step is a recorded step the process can resume from
    extra = {"n_agents": 4, "t_final": 7.0, "T_c": 0.01, "tau": 0.0, "T_s": 1e-3}
    fw, opts = _framework("ch7-consensus", **extra, record_dt=0.01)
    # a switched graph, 3 s in: the chain 0 <- 1 <- 2 <- 3 (i listens to i + 1), so agent
    # 3 (of the restarted process) listens to nobody and its ideal agent coasts from the
    # switch on
    chain = np.zeros((4, 4))
    chain[[0, 1, 2], [1, 2, 3]] = 1.0
    t_switch = 3.0
    graphs = [fw.topology, FixedTopology(chain)]
    fw = dataclasses.replace(fw, topology=SwitchingTopology(times=[0.0, t_switch], graphs=graphs))
    killed = {}

    def kill_one(cluster):
        def later():
            time.sleep(0.6)  # 0.4 s into the run
            killed["pid"] = cluster.pids[1]
            os.kill(killed["pid"], signal.SIGKILL)

        threading.Thread(target=later, daemon=True).start()

    with Cluster(2, clock="realtime", fault_timeout=0.3, restart=1) as cluster:
        res = cluster.run(fw, opts, on_start=kill_one)
        pids = cluster.pids + [killed["pid"]]
    d = res.attrs["distributed"]
    ev = d["events"]
    assert pids[1] != pids[2]  # a new process hosts agents 2 and 3
    restarts = [e for e in ev if e["event"] == "restarted"]
    assert len(restarts) == 1 and restarts[0]["agents"] == [2, 3]
    t_resume = restarts[0]["time"]
    assert 0.2 < t_resume < 0.8  # the last ideal state published before the kill
    # process 0 dropped agents 2 and 3, then re-admitted them when their messages arrived
    for a in (2, 3):
        drop = [e["time"] for e in ev if e["event"] == "dropped" and e["agent"] == a]
        back = [e["time"] for e in ev if e["event"] == "rejoined" and e["agent"] == a]
        assert drop and back and min(back) > min(drop) > t_resume, (a, ev)
    assert d["dead_processes"] == [] and res.attrs["alive"].all()
    # every agent's final state finite, the restarted agents tracking their ideal agents;
    # the restarted agents' rows hold NaN only between the resume step and their start
    x, q, qi = res.signals["x"], res.signals["q"], res.signals["q_ideal"]
    assert np.all(np.isfinite(x[-1])) and np.all(np.isfinite(qi[-1]))
    k0 = round(t_resume / 0.01)
    assert np.all(np.isfinite(x[k0:, 2:])) and np.all(np.isnan(x[:k0, 2:]))
    assert np.all(np.isfinite(x[:, :2]))
    err = np.linalg.norm(q[k0:, 2:] - qi[k0:, 2:], axis=-1)
    assert err.max() < 0.05
    # the restarted ideal agents continue from their last published states
    assert np.max(np.abs(qi[k0 + 1, 2:] - qi[k0, 2:])) < 0.05
    # ... and switch graphs at the run's switching time: from it on they coast
    ks = round(t_switch / 0.01)
    pi = res.signals["p_ideal"]
    assert np.max(np.abs(pi[ks - 20, 3] - pi[ks, 3])) > 1e-6  # (still converging before)
    np.testing.assert_array_equal(pi[ks:, 3], np.broadcast_to(pi[ks, 3], pi[ks:, 3].shape))
    assert not [pid for pid in pids if _alive(pid)]


def test_realtime_gilbert_elliott_drops_what_the_in_process_model_drops():
    """On the real-time clock a link's Gilbert-Elliott channel drops the messages the
    in-process model drops (the same counter-based draws, one channel transition per
    broadcast), whatever the transport's timing: up to the messages not received by the
    end of the run, the counts per link are the in-process ones."""
    extra = {"n_agents": 4, "t_final": 2.0, "T_c": 0.01, "tau": 0.0, "T_s": 1e-3}
    extra.update(loss="gilbert_elliott", p_gb=0.2, p_bg=0.3, p_loss_good=0.0, p_loss_bad=1.0)
    fw, opts = _framework("ch7-consensus", **extra)
    ref = simulate_framework(fw, **opts).attrs["network"]
    with Cluster(2, clock="realtime") as cluster:
        pids = cluster.pids
        res = cluster.run(fw, opts)
    assert res.status == "success", res.message
    net = res.attrs["network"]
    sent, lost = np.asarray(net["sent"]), np.asarray(net["lost"])
    ref_sent, ref_lost = np.asarray(ref["sent"]), np.asarray(ref["lost"])
    # the channel is on: about its stationary loss rate p_gb / (p_gb + p_bg) = 0.4
    assert 0.25 < ref_lost.sum() / ref_sent.sum() < 0.55
    missing = ref_sent - sent
    assert missing.min() >= 0 and missing.max() <= 5, missing
    assert np.all(ref_lost - lost >= 0) and np.all(ref_lost - lost <= missing)
    assert not [pid for pid in pids if _alive(pid)]


def test_cli_agents_outputs_bad_input_and_interrupt(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    cmd = [sys.executable, "-m", "l1coord.cli", "agents"]
    # bad input: one line, non-zero status, no process started (the run would need seconds)
    held = socket.socket()
    held.bind(("127.0.0.1", 0))  # a loopback port in use: the endpoint cannot be bound
    held.listen()
    busy = f"tcp/127.0.0.1:{held.getsockname()[1]}"
    bad = [
        ["nope", "--processes", "2"],
        ["ch7-consensus", "--processes", "9", "--set", "n_agents=4", "--set", "T_c=0.01"],
        ["ch7-consensus", "--processes", "2", "--set", "T_c=0.01", "--listen", busy],
        ["ch7-consensus", "--processes", "2", "--set", "T_c=0.01", "--restart", "-1"],
    ]
    for args in bad:
        r = subprocess.run(cmd + args + ["--out", str(tmp_path / "bad")], env=env, text=True,
                           capture_output=True, timeout=120)  # fmt: skip
        assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "error" in r.stderr and not (tmp_path / "bad" / "metrics.json").exists()
    held.close()
    # a lock-step run writes what 'l1coord run' writes, with the same values
    params = {**SMALL, "animation_frames": 4}
    sets = [a for k, v in params.items() for a in ("--set", f"{k}={v}")]
    out = tmp_path / "run"
    r = subprocess.run(cmd + ["ch7-consensus", "--processes", "2", "--out", str(out), "--json"]
                       + sets, env=env, text=True, capture_output=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    spec = scenarios.get("ch7-consensus").replace(**params)
    written = sorted(str(f.relative_to(out)) for f in out.rglob("*") if f.is_file())
    assert written == sorted(spec.outputs)
    ref = scenarios.run(spec, None).dataset
    import xarray as xr

    with xr.open_dataset(out / "result.nc") as ds:
        assert list(ds["tracker"].values) == list(ref["tracker"].values)
        for name in ("q", "v", "q_ideal", "u", "sigma_hat", "metric_position_disagreement"):
            a, b = ds[name].values, ref[name].values
            assert np.allclose(a, b, rtol=0, atol=1e-9, equal_nan=True), name
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "success" and doc["distributed"]["processes"] == 2
    per = doc["distributed"]["per_tracker"]
    assert set(per) == set(ref["tracker"].values)
    assert all(d["messages_published"] == 4 * 5 for d in per.values())
    net = doc["metrics"]["tracking"]["l1"]["network"]
    assert net["messages_sent"] > 0 and net["delivery_ratio"] == 1.0
    # Ctrl-C, and the command's death: no agent process survives
    args = ["ch7-consensus", "--processes", "2", "--clock", "realtime", "--no-figures"]
    args += ["--set", "T_c=0.01", "--set", "n_agents=4", "--set", "t_final=60"]
    for sig, code in ((signal.SIGINT, 130), (signal.SIGKILL, -signal.SIGKILL)):
        out = ["--out", str(tmp_path / "int")]
        pipe = subprocess.PIPE
        proc = subprocess.Popen(cmd + args + out, env=env, stdout=pipe, stderr=pipe, text=True)
        children = []
        deadline = time.time() + 120
        while len(children) < 2 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.2)
            children = _children(proc.pid)
        assert len(children) == 2
        time.sleep(1.0)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == code, err
        deadline = time.time() + 15
        while [pid for pid in children if _alive(pid)] and time.time() < deadline:
            time.sleep(0.2)
        assert not [pid for pid in children if _alive(pid)], sig
        assert not (tmp_path / "int" / "metrics.json").exists()


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                ppid = int(fh.read().split(")")[-1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmdline = fh.read()
        except (OSError, ValueError):
            continue
        if ppid == pid and b"l1coord.distributed.worker" in cmdline:
            out.append(int(entry))
    return out
