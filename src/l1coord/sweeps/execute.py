"""Running a sweep: tasks, batches, executors, resume.

The runs of a sweep (grid points times seeds, in grid order, seeds fastest)
are cut into tasks of ``batch_size`` consecutive runs.  A task of a scenario
with a ``batch_runner`` runs its runs in one compiled loop: the runs of one
grid point go to ``batch_runner(spec, seeds, threads=1)``; a batch runner
that also takes the keyword ``specs`` (one spec per run, e.g. ``ch2-mimo``'s)
gets the runs of several grid points that share the loop structure in one
call.  If a batch raises (say one grid point has an invalid value), its runs
are repeated one by one so that each run's own error is recorded.  Scenarios
without a batch runner, and ``batch_size=1``, run one run per task through
``runner(spec, seed)``.

Executors
---------
``"local"``
    A Dask ``LocalCluster`` on 127.0.0.1 with one single-threaded worker
    process per core, started and closed by the sweep.
``"cluster"``
    An existing Dask cluster: ``scheduler="tcp://host:port"`` or the
    ``DASK_SCHEDULER_ADDRESS`` environment variable.
``"serial"``
    Every task in this process, in order (for debugging).

Workers run with ``NUMBA_NUM_THREADS=1`` and the client's ``NUMBA_CACHE_DIR``
and ``L1COORD_CACHE_DIR`` (a worker that sets its own keeps them), so they
share one compile cache and do not oversubscribe the cores.  Results travel
back to the client, which writes each run's record (``DIR/points``) as soon
as its task finishes; a task lost with a worker is rerun by Dask on another.
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
import pathlib
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .._outdir import locked_output_dir
from .._validate import progress_callback
from ..errors import L1CoordError, ParameterTypeError, SimulationError, ValidationError, describe
from ..sim.result import atomic_write
from .spec import SweepSpec, point_key
from .store import (
    FORMATS,
    PointStore,
    assemble_dataset,
    flatten_metrics,
    require_format,
    save_dataset,
)

__all__ = [
    "Task",
    "SweepResult",
    "SweepIncompleteError",
    "run_sweep",
    "make_tasks",
    "run_task",
    "auto_batch_size",
    "SchedulerError",
    "configure_worker_process",
    "EXECUTORS",
    "MAX_AUTO_BATCH",
]

EXECUTORS = ("auto", "local", "cluster", "serial")
#: Largest automatic batch size.
MAX_AUTO_BATCH = 64
_CACHE_VARS = ("NUMBA_CACHE_DIR", "L1COORD_CACHE_DIR")
_BUDGET_VAR = "L1COORD_MAX_MEMORY"  # l1coord._budget.ENV_VAR


class SweepIncompleteError(SimulationError):
    """Some runs of a sweep did not finish (lost tasks); the stored ones are kept."""


class SchedulerError(L1CoordError, ConnectionError):
    """The Dask scheduler cannot be reached, or the local cluster cannot start."""


@dataclass(frozen=True)
class Task:
    """Runs of one scenario sent to an executor together.

    Attributes
    ----------
    scenario : str
        Scenario id.
    runs : tuple of (key, overrides, seed)
        Each run's store key, its parameter overrides (fixed and grid values)
        and its seed.
    batch : bool
        Run them in one compiled loop where the scenario allows.
    """

    scenario: str
    runs: tuple[tuple[str, Mapping[str, Any], int | None], ...]
    batch: bool = True

    def __post_init__(self):
        if not self.runs:
            raise ValidationError(describe("runs", "at least one run", self.runs))


def configure_worker_process(env: Mapping[str, str]) -> None:
    """Set a worker's compile-cache directories (unless it has its own) and one Numba thread."""
    for key, val in env.items():
        if key in _CACHE_VARS:
            os.environ.setdefault(key, val)
        else:
            os.environ[key] = val
    if "numba" in sys.modules:
        import numba

        if numba.config.CACHE_DIR != os.environ.get("NUMBA_CACHE_DIR", numba.config.CACHE_DIR):
            numba.core.config.reload_config()
        numba.set_num_threads(1)


def _record(
    key: str, spec, seed, status: str, message: str, metrics: Mapping | None, timing: Mapping | None
) -> dict:
    return {
        "key": key,
        "scenario": spec.id,
        "seed": seed,
        "status": status,
        "message": message,
        "metrics": flatten_metrics(metrics or {}),
        "timing": {k: float(v) for k, v in (timing or {}).items() if isinstance(v, (int, float))},
    }


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, L1CoordError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _takes_specs(batch_runner: Callable) -> bool:
    try:
        return "specs" in inspect.signature(batch_runner).parameters
    except (TypeError, ValueError):
        return False


def _run_batched(specs: list, seeds: list) -> list:
    runner = specs[0].batch_runner
    if _takes_specs(runner):
        return list(runner(specs[0], seeds, threads=1, specs=specs))
    outcomes: list = []
    start = 0
    while start < len(specs):  # one call per grid point
        stop = start
        while stop < len(specs) and specs[stop] is specs[start]:
            stop += 1
        outcomes.extend(runner(specs[start], seeds[start:stop], threads=1))
        start = stop
    return outcomes


def run_task(task: Task) -> list[dict]:
    """Run a task's runs; a pure function of the task (what a worker executes).

    Returns
    -------
    list of dict
        One record per run, in order: ``key``, ``scenario``, ``seed``,
        ``status``, ``message``, flattened ``metrics`` and ``timing``.  A run
        that raises is recorded with status ``"failed"`` and the error as message.
    """
    from .. import scenarios

    specs, seeds, built = [], [], {}
    errors: dict[int, BaseException] = {}
    for i, (_key, overrides, seed) in enumerate(task.runs):
        ident = tuple(sorted((k, repr(v)) for k, v in overrides.items()))
        try:
            if ident not in built:
                built[ident] = scenarios.make(task.scenario, **overrides)
            specs.append(built[ident])
        except L1CoordError as exc:
            errors[i] = exc
            specs.append(None)
        seeds.append(seed)
    outcomes: list | None = None
    ok = [i for i in range(len(task.runs)) if i not in errors]
    if task.batch and len(ok) > 1 and specs[ok[0]].batch_runner is not None:
        try:
            got = _run_batched([specs[i] for i in ok], [seeds[i] for i in ok])
            outcomes = [None] * len(task.runs)
            for i, out in zip(ok, got):
                outcomes[i] = out
        except Exception:  # one bad run spoils a batch: repeat them one by one
            outcomes = None
    records = []
    for i, (key, _, seed) in enumerate(task.runs):
        if i in errors:
            spec = scenarios.get(task.scenario)
            records.append(_record(key, spec, seed, "failed", _error_text(errors[i]), None, None))
            continue
        spec = specs[i]
        if outcomes is not None:
            out = outcomes[i]
        else:
            try:
                out = scenarios.run(spec, seed)
            except Exception as exc:
                records.append(_record(key, spec, seed, "failed", _error_text(exc), None, None))
                continue
        records.append(_record(key, spec, seed, out.status, out.message, out.metrics, out.timing))
    return records


def auto_batch_size(n_runs: int, n_workers: int) -> int:
    """About four tasks per worker, at most ``MAX_AUTO_BATCH`` (64) runs per task."""
    return max(1, min(MAX_AUTO_BATCH, math.ceil(n_runs / (4 * max(1, n_workers)))))


def make_tasks(
    sweep: SweepSpec, todo: Sequence[tuple[str, Mapping, int | None]], batch_size: int
) -> list[Task]:
    """Cut the runs still to do into tasks of ``batch_size`` consecutive runs."""
    batch = batch_size > 1
    return [
        Task(sweep.scenario, tuple(todo[i : i + batch_size]), batch=batch)
        for i in range(0, len(todo), batch_size)
    ]


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    dataset : xarray.Dataset
        The assembled results.
    path : pathlib.Path
        The written result file (``sweep.nc`` or ``sweep.zarr``).
    n_runs, n_skipped, n_failed : int
        Runs in the sweep, runs found already stored (not rerun), runs whose
        status is not ``"success"``.
    executor : str
        ``"serial"``, ``"local"`` or ``"cluster"``.
    batch_size, n_tasks : int
        Runs per task and tasks sent.
    elapsed_s : float
        Wall time of the call.
    extra_files : dict of str to pathlib.Path
        Study outputs (tables, figures).
    """

    dataset: Any
    path: pathlib.Path
    n_runs: int
    n_skipped: int
    n_failed: int
    executor: str
    batch_size: int
    n_tasks: int
    elapsed_s: float
    extra_files: dict = field(default_factory=dict)


def _worker_env() -> dict[str, str]:
    env = {k: os.environ[k] for k in _CACHE_VARS if os.environ.get(k)}
    env["NUMBA_NUM_THREADS"] = "1"
    if os.environ.get(_BUDGET_VAR):
        env[_BUDGET_VAR] = os.environ[_BUDGET_VAR]
    return env


def _resolve_executor(executor: str, scheduler: str | None) -> tuple[str, str | None]:
    if executor not in EXECUTORS:
        raise ValidationError(describe("executor", f"one of {list(EXECUTORS)}", executor))
    if scheduler is not None and not isinstance(scheduler, str):
        raise ParameterTypeError(
            describe("scheduler", "an address such as 'tcp://127.0.0.1:8786'", scheduler)
        )
    from_env = os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if executor == "auto":
        executor = "cluster" if (scheduler or from_env) else "local"
    if executor == "cluster":
        scheduler = scheduler or from_env
        if not scheduler:
            raise ValidationError(
                describe(
                    "scheduler",
                    "the address of a running Dask scheduler for executor 'cluster'",
                    scheduler,
                    hint="pass --scheduler tcp://HOST:PORT or set DASK_SCHEDULER_ADDRESS",
                )
            )
    elif scheduler:
        raise ValidationError(
            describe("scheduler", f"no scheduler address with executor {executor!r}", scheduler)
        )
    return executor, scheduler


def _positive(name: str, value, allow_none: bool = True) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ParameterTypeError(describe(name, "a positive integer", value))
    return int(value)


def run_sweep(
    sweep: SweepSpec,
    out_dir: str | os.PathLike,
    *,
    executor: str = "auto",
    scheduler: str | None = None,
    n_workers: int | None = None,
    batch_size: int | None = None,
    fmt: str = "netcdf",
    progress: Callable[[int, int], None] | None = None,
    study: bool = True,
    figures: bool = True,
) -> SweepResult:
    """Run (or resume) a sweep and write its Dataset.

    Parameters
    ----------
    sweep : SweepSpec
    out_dir : path
        Output directory: ``points/`` (one record per finished run),
        ``sweep.json`` (the sweep's description), the result file, and study
        outputs.  Runs already stored there are not rerun.
    executor : {"auto", "local", "cluster", "serial"}
        ``"auto"``: ``"cluster"`` when ``scheduler`` or ``DASK_SCHEDULER_ADDRESS``
        is given, else ``"local"`` (see the module docstring).
    scheduler : str, optional
        Address of a running Dask scheduler, ``tcp://host:port``.
    n_workers : int, optional
        Worker processes of the local cluster (default ``os.cpu_count()``).
    batch_size : int, optional
        Runs per task (default :func:`auto_batch_size`); ``1`` runs each run
        as its own task through the scenario's ``runner``.
    fmt : {"netcdf", "zarr"}
        Result format (``zarr`` needs the optional zarr package).
    progress : callable, optional
        Called as ``progress(done, total)`` with the number of stored runs (those
        found in ``out_dir`` included) each time runs finish.  ``None`` (default):
        silent.
    study : bool
        Write the built-in studies that apply (Theorem 2.3.3 for a ``ch2-mimo``
        sweep over ``T_s``: table and figure; see :mod:`l1coord.sweeps.study`).
    figures : bool
        Draw the studies' figures.

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepIncompleteError
        Some tasks were lost (e.g. the cluster went away); rerun to resume.
    """
    t0 = time.perf_counter()
    if not isinstance(sweep, SweepSpec):
        raise ParameterTypeError(describe("sweep", "a SweepSpec", sweep))
    require_format(fmt)
    progress = progress_callback("progress", progress)
    executor, scheduler = _resolve_executor(executor, scheduler)
    n_workers = _positive("n_workers", n_workers)
    batch_size = _positive("batch_size", batch_size)
    out = pathlib.Path(out_dir)
    with locked_output_dir(out):  # refuses a second sweep into the same directory
        created = not out.exists()
        try:
            return _run_locked(
                sweep,
                out,
                t0,
                executor=executor,
                scheduler=scheduler,
                n_workers=n_workers,
                batch_size=batch_size,
                fmt=fmt,
                progress=progress,
                study=study,
                figures=figures,
            )
        except BaseException:
            if created and not any((out / "points").glob("*.json")):
                shutil.rmtree(out, ignore_errors=True)  # nothing stored: leave nothing
            raise


def _run_locked(
    sweep: SweepSpec,
    out: pathlib.Path,
    t0: float,
    *,
    executor,
    scheduler,
    n_workers,
    batch_size,
    fmt,
    progress,
    study,
    figures,
) -> SweepResult:
    store = PointStore(out)
    from .study import STUDY_FILES

    # the result file marks a complete sweep and the studies are made from it: remove them
    # before the first run, so that they never describe another sweep than sweep.json
    for name in (*FORMATS.values(), *STUDY_FILES):
        old = out / name
        if old.is_dir():
            shutil.rmtree(old)
        elif old.exists():
            old.unlink()
    import json

    text = json.dumps(sweep.describe(), indent=2)
    atomic_write(out / "sweep.json", lambda tmp: pathlib.Path(tmp).write_text(text + "\n"))

    runs, records = [], {}
    for point in sweep.points():
        spec = sweep.scenario_spec(point)
        overrides = {**sweep.params, **point.values}
        for seed in sweep.seed_list():
            key = point_key(spec.id, spec.values, seed)
            rec = store.load(key)
            if rec is not None:
                records[key] = rec
            else:
                runs.append((key, overrides, seed))
    n_total = sweep.n_runs()
    n_skipped = len(records)
    client = cluster = None
    lost: list[str] = []
    n_tasks = 0
    try:
        if runs and executor != "serial":
            from . import _dask

            env = _worker_env()
            if executor == "local":
                cluster, client = _dask.start_local(n_workers or os.cpu_count() or 1, env)
            else:
                client = _dask.connect(scheduler, env)
            width = _dask.n_threads(client)
        else:
            width = 1
        size = batch_size or auto_batch_size(len(runs), width)
        tasks = make_tasks(sweep, runs, size) if runs else []
        n_tasks = len(tasks)

        def store_all(recs):
            for rec in recs:
                store.save(rec)
                records[rec["key"]] = rec
            if progress is not None:
                progress(len(records), n_total)

        if progress is not None and n_skipped:
            progress(n_skipped, n_total)
        if executor == "serial":
            for task in tasks:
                store_all(run_task(task))
        elif tasks:
            from distributed import as_completed

            futures = [client.submit(run_task, task, pure=False) for task in tasks]
            which = {f.key: t for f, t in zip(futures, tasks)}
            with client.as_current():  # the sweep's client, not Dask's default
                for fut in as_completed(futures):
                    try:
                        store_all(fut.result())
                    except Exception as exc:  # lost task: its runs stay to do
                        lost.append(f"{len(which[fut.key].runs)} runs: {_error_text(exc)}")
                    finally:
                        fut.release()
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    missing = n_total - len(records)
    if missing:
        raise SweepIncompleteError(
            f"sweep into {str(out)!r}: {missing} of {n_total} runs did "
            f"not finish ({'; '.join(lost) or 'tasks lost'}); the "
            f"{len(records)} finished runs are stored, rerun the same "
            "command to resume"
        )
    ds = assemble_dataset(sweep, records)
    path = save_dataset(ds, out, fmt)
    extra = {}
    if study:
        from .study import write_studies

        extra = write_studies(sweep, ds, out, figures=figures)
    return SweepResult(
        dataset=ds,
        path=path,
        n_runs=n_total,
        n_skipped=n_skipped,
        n_failed=int(ds.attrs["n_failed"]),
        executor=executor,
        batch_size=size,
        n_tasks=n_tasks,
        elapsed_s=time.perf_counter() - t0,
        extra_files=extra,
    )
