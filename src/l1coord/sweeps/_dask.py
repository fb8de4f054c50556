"""Dask pieces of the sweep executor (imported only when a Dask executor runs)."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["WorkerSetup", "start_local", "connect", "n_threads"]

PLUGIN_NAME = "l1coord-sweep-setup"
_TRIM_KEY = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"


class WorkerSetup(WorkerPlugin):
    """Give every worker (also those joining later) the sweep's cache and thread settings.

    Parameters
    ----------
    env : mapping of str to str
        ``NUMBA_CACHE_DIR`` and ``L1COORD_CACHE_DIR`` of the client (used where
        the worker has none of its own) and ``NUMBA_NUM_THREADS=1``.
    """

    def __init__(self, env: Mapping[str, str]):
        self.env = dict(env)

    def setup(self, worker: Any) -> None:
        from .execute import configure_worker_process

        configure_worker_process(self.env)


def start_local(n_workers: int, env: Mapping[str, str]) -> tuple[LocalCluster, Client]:
    """A local cluster of ``n_workers`` processes with one thread each, on 127.0.0.1.

    No dashboard; the scheduler's HTTP server (Dask's metrics routes, which it starts
    even without a dashboard) listens on a free port of 127.0.0.1, not on Dask's default
    port 8787, so clusters started side by side do not contend for one port.  The client
    does not become Dask's default scheduler: the sweep submits its tasks to it, and the
    caller's own Dask setup is left as it was.

    The workers keep the C allocator's defaults, as a serial run has them: Dask would
    set ``MALLOC_TRIM_THRESHOLD_`` in each worker it spawns, which turns off glibc's
    dynamic mmap threshold, so that every large temporary array of a simulation is
    mapped and faulted in afresh (about ten times the page faults, and a tenth of a
    design evaluation's time).  A ``MALLOC_TRIM_THRESHOLD_`` of the caller's own
    environment still reaches the workers.
    """
    import dask

    with dask.config.set({_TRIM_KEY: None}):
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.ERROR,
            env=dict(env),
        )
    try:
        client = Client(cluster, set_as_default=False)
        client.register_plugin(WorkerSetup(env), name=PLUGIN_NAME)
    except BaseException:
        cluster.close()
        raise
    return cluster, client


def connect(address: str, env: Mapping[str, str]) -> Client:
    """A client of the running scheduler at ``address``, with the worker setup registered.

    Waits up to Dask's ``distributed.comm.timeouts.connect`` for the scheduler.  The
    client does not become Dask's default scheduler (see :func:`start_local`).
    """
    import dask

    from .execute import SchedulerError

    timeout = dask.config.get("distributed.comm.timeouts.connect")
    try:
        client = Client(address, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SchedulerError(
            f"argument 'scheduler': cannot connect to the Dask scheduler at "
            f"{address!r} within {timeout} ({type(exc).__name__}: "
            f"{' '.join(str(exc).split())[:200]}); start one with "
            "'dask scheduler' or check the address"
        ) from None
    try:
        client.register_plugin(WorkerSetup(env), name=PLUGIN_NAME)
    except BaseException:
        client.close()
        raise
    return client


def n_threads(client: Client) -> int:
    """Total worker threads of the cluster (at least 1)."""
    workers = client.scheduler_info().get("workers", {})
    return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
