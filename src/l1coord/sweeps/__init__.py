"""Parameter sweeps and Monte Carlo studies, on one machine or on a Dask cluster.

A sweep (:class:`SweepSpec`) is a scenario id, a grid over the scenario's
parameters, fixed overrides and a number of seeds.  :func:`run_sweep` runs
``run(spec, seed)`` at every grid point and seed (in batches through the
scenario's ``batch_runner`` where it has one), stores every finished run in
``DIR/points/``, resumes from there, and writes one xarray Dataset with a
dimension per grid axis plus ``seed``.  See :mod:`l1coord.sweeps.spec` (grid,
seeds), :mod:`l1coord.sweeps.store` (how metrics become variables, resume),
:mod:`l1coord.sweeps.execute` (batches, executors) and
:mod:`l1coord.sweeps.study` (Theorem 2.3.3).
"""

from .execute import (
    EXECUTORS,
    SchedulerError,
    SweepIncompleteError,
    SweepResult,
    Task,
    auto_batch_size,
    make_tasks,
    run_sweep,
    run_task,
)
from .spec import (
    NOMINAL_SEED,
    GridPoint,
    SweepSpec,
    load_sweep_config,
    parse_grid_values,
    point_key,
    sweep_seeds,
)
from .store import (
    FORMATS,
    PointFileWarning,
    PointStore,
    assemble_dataset,
    flatten_metrics,
    save_dataset,
)
from .study import TheoremCurve, theorem_233_curves, theorem_233_table, write_studies

__all__ = [
    "EXECUTORS",
    "FORMATS",
    "NOMINAL_SEED",
    "GridPoint",
    "PointFileWarning",
    "PointStore",
    "SchedulerError",
    "SweepIncompleteError",
    "SweepResult",
    "SweepSpec",
    "Task",
    "TheoremCurve",
    "assemble_dataset",
    "auto_batch_size",
    "flatten_metrics",
    "load_sweep_config",
    "make_tasks",
    "parse_grid_values",
    "point_key",
    "run_sweep",
    "run_task",
    "save_dataset",
    "sweep_seeds",
    "theorem_233_curves",
    "theorem_233_table",
    "write_studies",
]
