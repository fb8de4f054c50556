"""A sweep on an existing Dask cluster (scheduler and two workers on 127.0.0.1).

One worker is killed mid-sweep; the sweep still completes with every run
present exactly once and equal to the serial result.  Every process started
here is stopped by the fixtures' finalizers, also when a test fails.
"""

import signal
import subprocess

import pytest
from _sweep_helpers import ROOT, assert_same_results, cli, env, free_port, stop, wait_for

from l1coord.sweeps import SweepSpec, run_sweep

GRID = {"k": [40, 80, 160]}
PARAMS = {"t_final": 1.0, "T_s": 1e-4}


@pytest.fixture
def cluster(tmp_path, request):
    """``dask scheduler`` and two ``dask worker`` processes; yields (address, workers)."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []

    def finalize():
        for p in reversed(procs):
            stop(p)

    request.addfinalizer(finalize)
    sched_log = tmp_path / "scheduler.log"
    with open(sched_log, "w") as log:
        procs.append(
            subprocess.Popen(
                [
                    "dask",
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(port),
                    "--no-dashboard",
                    "--no-show",
                ],
                stdout=log,
                stderr=log,
                env=env(),
                cwd=tmp_path,
            )
        )
    wait_for(lambda: "Scheduler at:" in sched_log.read_text(), 60, "the scheduler", interval=0.1)
    workers, logs = [], []
    for i in range(2):
        wlog = tmp_path / f"worker{i}.log"
        logs.append(wlog)
        with open(wlog, "w") as log:
            p = subprocess.Popen(
                [
                    "dask",
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    f"w{i}",
                    "--death-timeout",
                    "60",
                ],
                stdout=log,
                stderr=log,
                env=env(),
                cwd=tmp_path,
            )
        procs.append(p)
        workers.append(p)
    for wlog in logs:
        wait_for(
            lambda wlog=wlog: "Registered to" in wlog.read_text(),
            60,
            f"worker {wlog.name}",
            interval=0.1,
        )
    return address, workers


@pytest.mark.slow
def test_a_sweep_survives_a_killed_worker(cluster, tmp_path):
    address, workers = cluster
    out = tmp_path / "out"
    points = out / "points"
    sweep = subprocess.Popen(
        cli(
            "sweep",
            "ch2-mimo",
            "--grid",
            "k=40,80,160",
            "--seeds",
            "4",
            "--set",
            "t_final=1.0",
            "--set",
            "T_s=1e-4",
            "--scheduler",
            address,
            "--batch-size",
            "1",
            "--out",
            str(out),
            "--quiet",
        ),
        cwd=ROOT,
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(
            lambda: points.is_dir() and len(list(points.glob("*.json"))) >= 1,
            120,
            "the first stored run",
        )
        before = len(list(points.glob("*.json")))
        workers[1].send_signal(signal.SIGKILL)
        workers[1].wait(10)
        _, err = sweep.communicate(timeout=180)
    finally:
        stop(sweep)
    assert before < 12
    assert sweep.returncode == 0, err
    assert workers[0].poll() is None  # the survivor did the rest
    files = sorted(points.glob("*.json"))
    assert len(files) == 12 and len({f.name for f in files}) == 12
    serial = run_sweep(
        SweepSpec("ch2-mimo", grid=GRID, seeds=4, params=PARAMS),
        tmp_path / "serial",
        executor="serial",
    ).dataset
    import xarray as xr

    with xr.open_dataset(out / "sweep.nc") as ds:
        assert (ds["status"] == "success").all()
        assert_same_results(ds.load(), serial)


@pytest.mark.slow
def test_sweep_through_dask_scheduler_address_variable(cluster, tmp_path):
    address, _ = cluster
    e = env()
    e["DASK_SCHEDULER_ADDRESS"] = address
    out = tmp_path / "out"
    proc = subprocess.run(
        cli(
            "sweep",
            "ch2-mimo",
            "--grid",
            "k=40,80",
            "--set",
            "t_final=0.5",
            "--set",
            "T_s=1e-4",
            "--out",
            str(out),
        ),
        cwd=ROOT,
        env=e,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert "executor cluster" in proc.stdout and (out / "sweep.nc").exists()


def test_an_unreachable_scheduler_is_a_one_line_error(tmp_path):
    port = free_port()
    proc = subprocess.run(
        cli(
            "sweep",
            "ch2-mimo",
            "--set",
            "t_final=0.1",
            "--scheduler",
            f"tcp://127.0.0.1:{port}",
            "--out",
            str(tmp_path),
            "--quiet",
        ),
        cwd=ROOT,
        env={**env(), "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and "cannot connect to the Dask scheduler" in proc.stderr


def test_local_clusters_side_by_side_listen_on_free_loopback_ports():
    # Dask's scheduler starts an HTTP server even without a dashboard, on port 8787 by
    # default: two local clusters at once (two sweeps, or a sweep beside a tune) would
    # contend for it. Each listens on a free port of 127.0.0.1 instead. Neither client
    # becomes Dask's default scheduler, so closing them in any order leaves none behind.
    import distributed

    from l1coord.sweeps._dask import start_local

    with pytest.raises(ValueError):
        distributed.default_client()  # none before
    started = [start_local(1, {}) for _ in range(2)]
    try:
        servers = [cluster.scheduler.http_server for cluster, _ in started]
        assert [s.address for s in servers] == ["127.0.0.1", "127.0.0.1"]
        ports = [s.port for s in servers]
        assert 8787 not in ports and ports[0] != ports[1] and min(ports) > 0
        for cluster, client in started:
            assert cluster.scheduler.address.startswith("tcp://127.0.0.1:")
            assert client.submit(sum, [1, 2]).result() == 3
        with pytest.raises(ValueError):
            distributed.default_client()
    finally:
        for cluster, client in started:
            client.close()
            cluster.close()
    with pytest.raises(ValueError):
        distributed.default_client()


def test_local_cluster_workers_keep_the_allocator_defaults(monkeypatch):
    # Dask sets MALLOC_TRIM_THRESHOLD_ in every worker it spawns, which turns off glibc's
    # dynamic mmap threshold: each large temporary array of a run is then mapped and
    # faulted in afresh (about ten times the page faults, and 10 % of a design
    # evaluation's time on the cluster). A local cluster's workers keep the allocator
    # that a serial run has, or the user's own setting; the thread limits stay.
    import os

    from l1coord.sweeps._dask import start_local

    def worker_env():
        import os

        names = ("MALLOC_TRIM_THRESHOLD_", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        return tuple(os.environ.get(k) for k in names)

    for user_value in (None, "262144"):
        if user_value is None:
            monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
        else:
            monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", user_value)
        cluster, client = start_local(1, {"NUMBA_NUM_THREADS": "1"})
        try:
            (got,) = client.run(worker_env).values()
        finally:
            client.close()
            cluster.close()
        assert got == (user_value, "1", "1")
    assert os.environ.get("MALLOC_TRIM_THRESHOLD_") == "262144"
