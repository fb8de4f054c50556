"""A pure-Python ideal agent that joins a distributed l1coord run over Zenoh.

``run_agent`` uses only ``zenoh`` and ``struct``: it is what a ROS 2 node behind a
Zenoh bridge or an embedded ``zenoh-pico`` agent would do.  It hosts one ideal
agent of the chapter-7 consensus law ``u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i -
p_j))``, publishes its ideal state every ``T_c`` under ``l1coord/<run-id>/ideal/<i>``
(the message schema of ``docs/distributed.md``) and reads its neighbours' with the
communication model's delay ``tau`` (a whole number of steps) and zero-order hold.
On the lock-step clock it publishes its state of each broadcast step, then waits
for its neighbours' of the same step.

``main`` starts one l1coord agent process hosting the other agents, runs the
pure-Python agent beside it, and compares both with the in-process framework.
"""

import json
import math
import struct
import threading

HEADER = struct.Struct("<BBHIQqqd")  # version, kind, dim, agent, seq, step, wall_ns, t


def run_agent(endpoints, run_id, me, q0, p0, neighbours, gamma, h, T_c, tau, t_final, ready):
    """Run ideal agent ``me`` from ``(q0, p0)``; ``neighbours``: ``[(j, a_ij), ...]``.

    Returns its ideal positions at every broadcast step.  ``ready`` (a
    ``threading.Event``) is set once the agent is connected and subscribed.
    """
    import time

    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps(list(endpoints)))
    session = zenoh.open(cfg)
    dim = len(q0)
    q, p = list(map(float, q0)), list(map(float, p0))
    inbox, cond = {}, threading.Condition()

    def on_sample(sample):
        data = bytes(sample.payload.to_bytes())
        version, kind, d, agent, _, step, _, _ = HEADER.unpack_from(data)
        if version != 1 or kind != 0 or d != dim:
            return
        x = struct.unpack_from(f"<{2 * d}d", data, HEADER.size)
        with cond:
            inbox[(agent, step)] = (x[:d], x[d:])
            cond.notify_all()

    session.declare_subscriber(f"l1coord/{run_id}/ideal/*", on_sample)
    pub = session.declare_publisher(
        f"l1coord/{run_id}/ideal/{me}", congestion_control=zenoh.CongestionControl.BLOCK
    )
    alive = set()
    session.liveliness().declare_subscriber(
        f"l1coord/{run_id.rsplit('-', 1)[0]}/alive/*",
        lambda s: alive.add(str(s.key_expr)),
        history=True,
    )
    while len(alive) < len(endpoints):  # every process of the run is connected
        time.sleep(0.02)
    ready.set()
    n_c, ds = round(T_c / h), math.ceil(tau / h - 1e-9)
    n_total = round(t_final / h)
    held, path, seq = {}, [], 0
    for k in range(n_total + 1):
        if k % n_c == 0:
            pub.put(HEADER.pack(1, 0, dim, me, seq, k, time.time_ns(), k * h) + struct.pack(
                f"<{2 * dim}d", *q, *p
            ))  # fmt: skip
            seq += 1
            path.append(list(q))
            with cond:  # lock step: the neighbours' states of this step
                while not all((j, k) in inbox for j, _ in neighbours):
                    cond.wait(0.05)
        s = k - ds  # the messages sent at step s arrive now
        if s >= 0 and s % n_c == 0:
            with cond:
                for j, _ in neighbours:
                    held[j] = inbox.pop((j, s))
        if k == n_total:
            break
        u = [0.0] * dim
        for j, w in neighbours:
            if j in held:
                qj, pj = held[j]
                for a in range(dim):
                    u[a] -= w * ((q[a] - qj[a]) + gamma * (p[a] - pj[a]))
        hh = 0.5 * h * h
        for a in range(dim):  # exact step of the double integrator, u held over h
            q[a] += h * p[a] + hh * u[a]
            p[a] += h * u[a]
    session.close()
    return path


def main(t_final=0.05):
    """Agents 0-2 in one l1coord process, agent 3 in ``run_agent``; returns the largest
    difference from the in-process framework (ideal positions)."""
    import numpy as np

    from l1coord import scenarios
    from l1coord.distributed import Cluster
    from l1coord.distributed.scenario import probe
    from l1coord.framework import simulate_framework

    params = {"n_agents": 4, "t_final": t_final, "T_c": 0.01, "tau": 0.01, "record_dt": 0.01}
    fw, options = probe(scenarios.get("ch7-consensus").replace(**params), None)
    reference = simulate_framework(fw, **options)
    me = fw.n_agents - 1
    indptr, indices, weights = fw.topology.csr()
    nbrs = [(int(indices[e]), float(weights[e])) for e in range(indptr[me], indptr[me + 1])]
    with Cluster(1) as cluster:
        run_id = cluster.next_run_id
        ready, out = threading.Event(), {}
        args = (list(cluster.endpoints.values()), run_id, me, fw.q0[me], fw.p0[me], nbrs)
        args += (fw.law.gamma, options["h"], fw.comm.T_c, fw.comm.tau, t_final, ready)
        agent = threading.Thread(target=lambda: out.setdefault("path", run_agent(*args)))
        agent.start()
        ready.wait(60)
        result = cluster.run(fw, options, owner=[0] * me + [-1])
        agent.join(60)
    engine = np.abs(result.q_ideal[:, :me] - reference.q_ideal[:, :me]).max()
    step = round(fw.comm.T_c / options["h"]) // options["record_every"]
    own = np.abs(np.array(out["path"]) - reference.q_ideal[::step, me]).max()
    return {"engine_agents": float(engine), "python_agent": float(own)}


if __name__ == "__main__":
    print(main())
