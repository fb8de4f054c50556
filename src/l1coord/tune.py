"""Automatic tuning of a scenario's design parameters (``l1coord tune``).

A study searches numeric parameters of a registered scenario, each in a range
``name=low:high[:log]``, to minimise

.. math::

    J = \\overline{e} + w_{effort}\\,\\overline{E} + w_{hf}\\,\\overline{H},

the mean over the Monte Carlo seeds of the scenario's tracking error ``e``,
control effort ``E`` and high-frequency content ``H`` of the control (the metric
names per scenario are in :data:`OBJECTIVES`), subject to constraints:

* ``delay_margin>=VALUE``: the time-delay margin of the design's loop by
  simulation (:func:`l1coord.analysis.scenario_delay_margin`) at least ``VALUE``
  seconds; ``VALUE`` may be ``default``, the margin of the scenario's own
  (unmodified) design;
* ``l1_condition``: the L1 design condition of the scenario holds (for
  ``ch2-mimo`` the chapter-2 input sign condition of
  :func:`l1coord.l1.design.check_input_condition` on the box ``CH2_BOX``; for
  ``l1-state-feedback`` ``lambda = ||G||_L1 L < 1`` of
  :func:`l1coord.l1.design.l1_stability_lambda` with the Lipschitz bound stated
  in ``SF_LIPSCHITZ``).

Sampler: Optuna's TPE with these constraints (infeasible trials rank behind
feasible ones).  Storage: SQLite in the output directory, so rerunning the same
command resumes the study and a finished study can be inspected with Optuna's
tools.  Evaluations: as many trials are in flight as there are workers; a
finished trial is told at once and the next one asked, so no worker waits for
another's design (with Optuna's constant liar for the trials still running).
A trial's Monte Carlo runs are batched through the sweep engine's
:func:`l1coord.sweeps.run_task` (one compiled loop per trial) on the local Dask
cluster, an existing scheduler or serially; finished runs are kept in the sweep
store ``DIR/points/``.  Serially a study is reproducible from its sampler seed; in
parallel the trials asked depend on the order in which evaluations finish.

``T_s`` is the adaptation period and must be a multiple of the integration
step: a sampled ``T_s`` is snapped to ``t_final / n`` (whole number of periods
in the horizon) when the scenario's ``h`` follows ``T_s``, or to a multiple of
``h``.

Outputs in ``DIR``: ``study.db``, ``best.toml`` (parameters for
``l1coord run SCENARIO --config best.toml``), ``trials.csv``, ``pareto.png``
(error against delay margin, effort as colour) and ``summary.json``.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._optional import require
from ._validate import progress_callback
from .errors import (
    ConfigError,
    L1CoordError,
    UnknownNameError,
    ValidationError,
    describe,
    did_you_mean,
)

if TYPE_CHECKING:
    from .scenarios.spec import ScenarioSpec

__all__ = [
    "ParamRange",
    "Constraint",
    "OBJECTIVES",
    "parse_param",
    "parse_constraint",
    "evaluate_design",
    "tune",
    "TuneResult",
]

#: Metric names (flattened, as in sweeps) of the objective's terms per scenario.
OBJECTIVES = {
    "ch2-mimo": {
        "error": "max_abs_y_minus_r_after_transient",
        "effort": "control_effort",
        "hf": None,
    },
    "l1-state-feedback": {
        "error": "l1.max_abs_y_minus_y_des_after_transient",
        "effort": "l1.control_effort",
        "hf": "l1.high_frequency_content_u",
    },
}

#: Lipschitz bound ``L`` of the state-feedback example's matched uncertainty for
#: ``l1_condition`` (our choice, stated): ``f1 = (25 - a1(t)) x1 + (10 - a2(t)) x2 +
#: c_s sin x1 + c_q x2 |x2|`` against ``A_m = [[0, 1], [-25, -10]]``, with
#: ``a1 in [0.5, 1.5]``, ``a2 in [-0.8, -0.2]``, ``c_s = 1``, ``c_q = 0.3`` and
#: ``|x2| <= 2``: ``L = (24.5 + 1) + (10.8 + 1.2) = 37.5``.
SF_LIPSCHITZ = 37.5

#: Box of the chapter-2 input condition (our choice, stated): states within +-1.2 and
#: inputs within +-5, so that |x1 u1| <= 6 stays below the sign change of df1/du1 near 7.2.
CH2_BOX = {"x_box": [(-1.2, 1.2)] * 4, "u_box": [(-5.0, 5.0), (-5.0, 5.0)]}


@dataclass(frozen=True)
class ParamRange:
    """A searched parameter: ``low <= value <= high``, on a log scale if ``log``."""

    name: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def describe(self) -> str:
        return f"{self.name}={self.low:g}:{self.high:g}{':log' if self.log else ''}"


@dataclass(frozen=True)
class Constraint:
    """``delay_margin >= bound`` (``bound`` None: the default design's margin) or
    ``l1_condition``."""

    name: str
    bound: float | None = None

    def describe(self) -> str:
        if self.name == "l1_condition":
            return "l1_condition"
        return f"delay_margin>={'default' if self.bound is None else f'{self.bound:g}'}"


def parse_param(text: str, spec: ScenarioSpec) -> ParamRange:
    """``"k=20:640:log"`` -> :class:`ParamRange` (checked against ``spec``'s parameters)."""
    name, sep, rng = str(text).partition("=")
    name = name.strip()
    if not sep or not name:
        raise ConfigError(f"argument --param: expected name=low:high[:log], got {text!r}")
    if name not in spec.params:
        raise UnknownNameError(
            f"argument --param: scenario {spec.id!r} has no parameter "
            f"{name!r}{did_you_mean(name, spec.params)}"
        )
    kind = spec.params[name].kind
    if kind not in ("float", "int"):
        raise ConfigError(
            f"argument --param {name}: a {kind} parameter cannot be searched "
            "(numeric parameters only)"
        )
    parts = [p.strip() for p in rng.split(":")]
    log = len(parts) == 3 and parts[2] == "log"
    if len(parts) not in (2, 3) or (len(parts) == 3 and not log):
        raise ConfigError(
            f"argument --param {name}: expected low:high or low:high:log, got {rng!r}"
        )
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"argument --param {name}: bounds must be numbers, got {rng!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise ConfigError(
            f"argument --param {name}: expected finite low < high, got {low:g}:{high:g}"
        )
    if log and low <= 0:
        raise ConfigError(f"argument --param {name}: a log range needs low > 0, got {low:g}")
    return ParamRange(name, low, high, log, kind == "int")


def parse_constraint(text: str, spec: ScenarioSpec) -> Constraint:
    """``"delay_margin>=0.02"``, ``"delay_margin>=default"`` or ``"l1_condition"``."""
    from .analysis import LOOPS

    t = str(text).replace(" ", "")
    if t == "l1_condition":
        if spec.id not in OBJECTIVES:
            raise ConfigError(
                f"argument --constraint: l1_condition is defined for "
                f"{', '.join(OBJECTIVES)}, not {spec.id!r}"
            )
        return Constraint("l1_condition")
    name, sep, value = t.partition(">=")
    if name != "delay_margin" or not sep:
        # an unquoted delay_margin>=X reaches us as "delay_margin": the shell took >=X
        # as a redirection of the output to a file named =X
        hint = (
            " (quote it, 'delay_margin>=...': the shell reads an unquoted >= as a redirection)"
            if t == "delay_margin"
            else ""
        )
        raise ConfigError(
            f"argument --constraint: expected delay_margin>=SECONDS, "
            f"delay_margin>=default or l1_condition, got {text!r}{hint}"
        )
    if spec.id not in LOOPS:
        raise ConfigError(
            f"argument --constraint: scenario {spec.id!r} has no delay margin "
            f"(defined for {', '.join(LOOPS)})"
        )
    if value == "default":
        return Constraint("delay_margin", None)
    try:
        bound = float(value)
    except ValueError:
        raise ConfigError(
            f"argument --constraint: delay margin must be a number of seconds "
            f"or 'default', got {value!r}"
        ) from None
    tau_max = LOOPS[spec.id].tau_max
    if not math.isfinite(bound) or bound <= 0 or bound >= tau_max:
        raise ConfigError(
            f"argument --constraint: delay_margin>={value} cannot be satisfied "
            f"or checked: margins are searched in (0, {tau_max:g}) s for "
            f"{spec.id!r}"
        )
    return Constraint("delay_margin", bound)


def _snap_T_s(values: dict, T_s: float) -> float:
    h = values.get("h")
    if h is None:
        n = max(1, round(values["t_final"] / T_s))
        return values["t_final"] / n
    n = max(1, round(T_s / h))
    return n * h


def design_values(spec: ScenarioSpec, params: dict) -> dict:
    """Overrides of one trial, ``T_s`` snapped to the step grid (module docstring)."""
    out = dict(params)
    if "T_s" in out:
        out["T_s"] = _snap_T_s({**spec.values, **out}, float(out["T_s"]))
    return out


#: The chapter-2 input condition by (plant class, plant parameters, B_m, W): it does
#: not depend on k, T_s or A_m, so a worker checks it once for all the designs of a
#: study that share them.
_CH2_CONDITION: dict[tuple, bool] = {}


def _l1_condition(spec) -> bool:
    from .l1.design import check_input_condition, l1_stability_lambda

    v = spec.values
    if spec.id == "ch2-mimo":
        from .scenarios.ch2 import build_ch2

        plant, ctrl, _ = build_ch2(dict(v))
        arrays = (plant.params, ctrl.B_m, ctrl.W)
        key = (type(plant).__qualname__,) + tuple(
            (np.shape(a), np.asarray(a, float).tobytes()) for a in arrays
        )
        if key not in _CH2_CONDITION:
            check = check_input_condition(plant, ctrl.B_m, ctrl.W, **CH2_BOX)
            _CH2_CONDITION[key] = bool(check.holds)
        return _CH2_CONDITION[key]
    from .l1.design import first_order_filter
    from .scenarios.l1_state_feedback import A_M, B_M

    # C(s) = omega K / (s + omega K) at the smallest input gain of the known range
    bw = v["K"] * v["omega_lo"]
    return bool(l1_stability_lambda(A_M, B_M[:, 0], first_order_filter(bw), SF_LIPSCHITZ).satisfied)


def evaluate_design(
    scenario_id: str,
    overrides: dict,
    seeds: list,
    store_dir: str | None,
    margin: bool,
    condition: bool,
) -> dict:
    """Objective terms and constraint values of one design (what a worker runs)."""
    from . import scenarios
    from .analysis import scenario_delay_margin
    from .sweeps import PointStore, Task, point_key, run_task

    t0 = time.perf_counter()
    try:
        spec = scenarios.make(scenario_id, **overrides)
    except L1CoordError as exc:
        return {"status": "failed", "message": str(exc)}
    store = PointStore(store_dir) if store_dir else None
    keys = [point_key(spec.id, spec.values, s) for s in seeds]
    records = {k: store.load(k) for k in keys} if store else {}
    todo = [(k, dict(overrides), s) for k, s in zip(keys, seeds) if records.get(k) is None]
    if todo:
        for rec in run_task(Task(scenario_id, tuple(todo), batch=len(todo) > 1)):
            records[rec["key"]] = rec
            if store is not None:
                store.save(rec)
    recs = [records[k] for k in keys]
    bad = [r for r in recs if r["status"] != "success"]
    out: dict = {"status": "success", "message": ""}
    if bad:
        return {"status": "failed", "message": bad[0]["message"] or bad[0]["status"]}
    names = OBJECTIVES[scenario_id]
    for term in ("error", "effort", "hf"):
        key = names[term]
        if key is None:
            out[term] = 0.0
            continue
        vals = [np.max(r["metrics"][key]) for r in recs]
        out[term] = float(np.mean(vals))
    try:
        if margin:
            out["delay_margin"] = float(scenario_delay_margin(spec).margin)
        if condition:
            out["l1_condition"] = _l1_condition(spec)
    except L1CoordError as exc:
        return {"status": "failed", "message": str(exc)}
    out["elapsed_s"] = time.perf_counter() - t0
    return out


@dataclass
class TuneResult:
    """Outcome of :func:`tune` (files in ``out_dir``)."""

    best_params: dict
    best: dict
    default: dict | None
    n_trials: int
    n_feasible: int
    out_dir: pathlib.Path
    files: dict
    elapsed_s: float

    def ratio(self) -> float | None:
        """Best tracking error over the default design's (``None`` without a default)."""
        if not self.default or not self.default.get("error"):
            return None
        return self.best["error"] / self.default["error"]


def _objective(ev: dict, w_effort: float, w_hf: float) -> float:
    return ev["error"] + w_effort * ev["effort"] + w_hf * ev["hf"]


def _violations(ev: dict, constraints, default_margin) -> list[float]:
    out = []
    for c in constraints:
        if c.name == "delay_margin":
            bound = default_margin if c.bound is None else c.bound
            out.append(bound - ev["delay_margin"])
        else:
            out.append(0.0 if ev["l1_condition"] else 1.0)
    return out


def tune(
    scenario_id: str,
    params: list[str],
    out_dir: str | os.PathLike,
    *,
    n_trials: int = 60,
    seeds: int = 4,
    base_seed: int = 0,
    constraints: list[str] = (),
    w_effort: float = 0.0,
    w_hf: float = 0.0,
    fixed: dict | None = None,
    executor: str = "auto",
    scheduler: str | None = None,
    n_workers: int | None = None,
    sampler_seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> TuneResult:
    """Run (or resume) a tuning study; see the module docstring.

    Parameters
    ----------
    scenario_id : str
        Registered scenario with an objective in :data:`OBJECTIVES`.
    params : list of str
        ``name=low:high[:log]`` per searched parameter.
    out_dir : path
        Study directory (resumed when it holds a study of the same search).
    n_trials : int
        Total trials of the study (a rerun adds only the missing ones).
    seeds, base_seed
        Monte Carlo seeds per trial (:func:`l1coord.sweeps.sweep_seeds`); 0 runs the
        nominal plant once.
    constraints : list of str
        ``delay_margin>=SECONDS``, ``delay_margin>=default`` or ``l1_condition``.
    w_effort, w_hf : float
        Weights of the control effort and the high-frequency content.
    fixed : dict, optional
        Parameter overrides held in every trial.
    executor : {"auto", "local", "cluster", "serial"}
        ``"auto"``: ``"cluster"`` with a ``scheduler``, else ``"local"``.
    scheduler : str, optional
        Dask scheduler address for ``executor="cluster"``.
    n_workers : int, optional
        Local cluster workers (default: one per core); trials in flight at once.
    sampler_seed : int
        Seed of the TPE sampler.
    progress : callable, optional
        Called as ``progress(done, total)`` with the number of finished trials after each
        trial; ``None`` (the default) reports nothing.
    """
    from . import scenarios
    from .scenarios.outputs import check_output_dir
    from .sweeps import sweep_seeds

    optuna = require("optuna", "l1coord tune")
    progress = progress_callback("progress", progress)
    t0 = time.perf_counter()
    spec = scenarios.get(scenario_id)
    if spec.id not in OBJECTIVES:
        raise ConfigError(
            f"scenario {spec.id!r} has no tuning objective; tunable: {', '.join(OBJECTIVES)}"
        )
    fixed = dict(fixed or {})
    base = spec.replace(**fixed)
    ranges = [parse_param(p, base) for p in params]
    if not ranges:
        raise ConfigError("argument --param: give at least one name=low:high[:log]")
    names = [r.name for r in ranges]
    if len(set(names)) != len(names):
        raise ConfigError(f"argument --param: a parameter is given twice: {names}")
    for r in ranges:
        if r.name in fixed:
            raise ConfigError(f"argument --param {r.name}: also fixed by --set")
    cons = [parse_constraint(c, base) for c in constraints]
    for name, w in (("w_effort", w_effort), ("w_hf", w_hf)):
        if not (math.isfinite(w) and w >= 0):
            raise ValidationError(describe(name, "a finite weight >= 0", w))
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise ValidationError(describe("trials", "a positive integer", n_trials))
    seed_list = sweep_seeds(seeds, base_seed) if seeds else [None]
    out = check_output_dir(out_dir)
    need_margin = True  # the Pareto figure shows every trial's margin
    need_cond = any(c.name == "l1_condition" for c in cons)

    search = {
        "scenario": spec.id,
        "params": [r.describe() for r in ranges],
        "constraints": [c.describe() for c in cons],
        "seeds": seeds,
        "base_seed": base_seed,
        "fixed": {k: str(v) for k, v in fixed.items()},
        "w_effort": w_effort,
        "w_hf": w_hf,
    }
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{out / 'study.db'}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # experimental-feature notices of Optuna
        sampler = optuna.samplers.TPESampler(
            seed=sampler_seed,
            constant_liar=True,
            constraints_func=lambda t: t.user_attrs.get("constraints", [0.0]),
        )
        study = optuna.create_study(
            study_name="l1coord-tune",
            storage=storage,
            sampler=sampler,
            direction="minimize",
            load_if_exists=True,
        )
    stored = study.user_attrs.get("search")
    if stored is None:
        study.set_user_attr("search", search)
    elif stored != search:
        raise ConfigError(
            f"{str(out)!r} holds a study of another search ({stored['params']}, "
            f"{stored['constraints']}); use another --out"
        )
    dists = {}
    for r in ranges:
        if r.integer:
            dists[r.name] = optuna.distributions.IntDistribution(
                int(math.ceil(r.low)), int(math.floor(r.high)), log=r.log
            )
        else:
            dists[r.name] = optuna.distributions.FloatDistribution(r.low, r.high, log=r.log)

    store_dir = str(out / "points")
    pool = _Pool(executor, scheduler, n_workers)
    try:
        default = study.user_attrs.get("default")
        if default is None:
            defaults = {r.name: base[r.name] for r in ranges}
            default = pool.map(
                [
                    (
                        spec.id,
                        {**fixed, **design_values(base, defaults)},
                        seed_list,
                        store_dir,
                        need_margin,
                        need_cond,
                    )
                ]
            )[0]
            default["params"] = defaults
            study.set_user_attr("default", default)
        default_margin = default.get("delay_margin")
        if any(c.bound is None for c in cons) and default.get("status") != "success":
            raise ConfigError(
                f"delay_margin>=default: the default design fails ({default.get('message')})"
            )
        for t in study.trials:  # trials of an interrupted study: failed, asked again
            if t.state == optuna.trial.TrialState.RUNNING:
                study.tell(t.number, state=optuna.trial.TrialState.FAIL)
        done = [t for t in study.trials if t.state.is_finished()]
        asked: dict[int, object] = {}

        def start(i: int) -> tuple:
            tr = study.ask(dists)
            asked[i] = tr
            ov = design_values(base, tr.params)
            tr.set_user_attr("design", {n: float(v) for n, v in ov.items()})
            return (spec.id, {**fixed, **ov}, seed_list, store_dir, need_margin, need_cond)

        def finish(i: int, ev: dict) -> None:
            tr = asked.pop(i)
            if ev["status"] != "success":
                tr.set_user_attr("message", ev.get("message", ""))
                study.tell(tr, state=optuna.trial.TrialState.FAIL)
            else:
                for key in ("error", "effort", "hf", "delay_margin", "l1_condition"):
                    if key in ev:
                        tr.set_user_attr(key, ev[key])
                tr.set_user_attr("constraints", _violations(ev, cons, default_margin))
                study.tell(tr, _objective(ev, w_effort, w_hf))
            if progress is not None:
                progress(len([t for t in study.trials if t.state.is_finished()]), n_trials)

        pool.run(max(n_trials - len(done), 0), start, finish)
    finally:
        pool.close()
    return _write_outputs(
        study,
        base,
        ranges,
        cons,
        default,
        out,
        w_effort,
        w_hf,
        time.perf_counter() - t0,
        fixed_keys=tuple(fixed),
    )


class _Pool:
    """Evaluate designs serially, on a local Dask cluster or on a scheduler."""

    def __init__(self, executor: str, scheduler: str | None, n_workers: int | None):
        from .sweeps.execute import _resolve_executor, _worker_env

        executor, scheduler = _resolve_executor(executor, scheduler)
        self.client = self.cluster = None
        self.width = 1
        if executor != "serial":
            from .sweeps import _dask

            env = _worker_env()
            if executor == "local":
                self.cluster, self.client = _dask.start_local(n_workers or os.cpu_count() or 1, env)
            else:
                self.client = _dask.connect(scheduler, env)
            self.width = _dask.n_threads(self.client)

    def map(self, jobs: list[tuple]) -> list[dict]:
        """Evaluate ``jobs`` and return their evaluations in order."""
        out: list[dict | None] = [None] * len(jobs)

        def finish(i: int, ev: dict) -> None:
            out[i] = ev

        self.run(len(jobs), jobs.__getitem__, finish)
        return out

    def run(self, n: int, start: Callable[[int], tuple], finish: Callable[[int, dict], None]):
        """Evaluate ``n`` jobs, at most :attr:`width` at a time.

        ``start(i)`` gives job ``i`` when a worker is free to take it, and ``finish(i,
        evaluation)`` receives it as soon as it is done, in order of completion: a worker
        never waits for another's design.  Serially, jobs run one after the other in order.
        """
        if self.client is None:
            for i in range(n):
                finish(i, evaluate_design(*start(i)))
            return
        from distributed import wait

        pending: dict = {}
        i = 0
        try:
            with self.client.as_current():  # the study's client, not Dask's default
                while i < n or pending:
                    while i < n and len(pending) < self.width:
                        pending[self.client.submit(evaluate_design, *start(i), pure=False)] = i
                        i += 1
                    done, _ = wait(list(pending), return_when="FIRST_COMPLETED")
                    for f in sorted(done, key=pending.__getitem__):
                        finish(pending.pop(f), self._result(f))
        finally:
            for f in pending:
                f.cancel()

    @staticmethod
    def _result(future) -> dict:
        try:
            return future.result()
        except Exception as exc:  # a lost worker: the trial fails, the study goes on
            return {"status": "failed", "message": f"{type(exc).__name__}: {exc}"}

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))


def _write_outputs(study, spec, ranges, cons, default, out, w_effort, w_hf, elapsed, fixed_keys=()):
    import optuna

    from .sim.result import atomic_write

    trials = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    feasible = [t for t in trials if all(c <= 0 for c in t.user_attrs.get("constraints", []))]
    files = {}
    header = (
        ["number", "state"]
        + [r.name for r in ranges]
        + ["objective", "error", "effort", "hf", "delay_margin", "l1_condition", "feasible"]
    )
    lines = [",".join(header)]
    for t in study.trials:
        design = t.user_attrs.get("design", t.params)
        ok = t in feasible
        row = [str(t.number), t.state.name] + [
            repr(float(design.get(r.name, math.nan))) for r in ranges
        ]
        row += ["" if t.value is None else repr(t.value)]
        row += [
            str(t.user_attrs.get(k, ""))
            for k in ("error", "effort", "hf", "delay_margin", "l1_condition")
        ]
        row += [str(ok)]
        lines.append(",".join(row))
    files["trials.csv"] = atomic_write(
        out / "trials.csv", lambda tmp: pathlib.Path(tmp).write_text("\n".join(lines) + "\n")
    )
    if not feasible:
        best_m = max((t.user_attrs.get("delay_margin", 0.0) for t in trials), default=0.0)
        raise ConfigError(
            f"no trial of {len(study.trials)} satisfies "
            f"{', '.join(c.describe() for c in cons)} (largest delay margin "
            f"found {best_m:.4g} s); the trials are in "
            f"{str(out / 'trials.csv')!r}"
        )
    best = min(feasible, key=lambda t: t.value)
    best_params = dict(best.user_attrs.get("design", best.params))
    best_ev = {
        k: best.user_attrs.get(k)
        for k in ("error", "effort", "hf", "delay_margin", "l1_condition")
        if k in best.user_attrs
    }
    best_ev["objective"] = best.value
    fixed = {k: v for k, v in spec.values.items() if k in fixed_keys and v is not None}
    text = (
        f"# l1coord tune {spec.id}: best feasible of {len(trials)} trials "
        f"(objective {best.value:.6g}); use: l1coord run {spec.id} --config best.toml\n"
        + "".join(f"{k} = {_toml_value(v)}  # held fixed\n" for k, v in fixed.items())
        + "".join(f"{k} = {_toml_value(v)}\n" for k, v in best_params.items())
    )
    files["best.toml"] = atomic_write(
        out / "best.toml", lambda tmp: pathlib.Path(tmp).write_text(text)
    )
    res = TuneResult(
        best_params=best_params,
        best=best_ev,
        default=default,
        n_trials=len(study.trials),
        n_feasible=len(feasible),
        out_dir=out,
        files=files,
        elapsed_s=elapsed,
    )
    summary = {
        "scenario": spec.id,
        "search": study.user_attrs.get("search"),
        "best": {"params": best_params, **best_ev},
        "default": default,
        "error_ratio_best_to_default": res.ratio(),
        "n_trials": res.n_trials,
        "n_feasible": res.n_feasible,
        "weights": {"effort": w_effort, "hf": w_hf},
    }
    from .scenarios.outputs import to_jsonable

    files["summary.json"] = atomic_write(
        out / "summary.json",
        lambda tmp: pathlib.Path(tmp).write_text(json.dumps(to_jsonable(summary), indent=2)),
    )
    files["pareto.png"] = _pareto_figure(trials, feasible, best, default, out / "pareto.png")
    res.files = files
    return res


def _pareto_front(points: np.ndarray) -> np.ndarray:
    """Mask of the non-dominated rows of ``points`` (every column minimised)."""
    keep = np.ones(len(points), dtype=bool)
    for i, p in enumerate(points):
        dom = np.all(points <= p, axis=1) & np.any(points < p, axis=1)
        keep[i] = not dom.any()
    return keep


def _pareto_figure(trials, feasible, best, default, path):
    from .plotting.common import new_figure, save_figure

    fig, axes = new_figure(1, 1, width=6.4, height=4.4)
    ax = axes[0, 0]
    have = [t for t in trials if "delay_margin" in t.user_attrs]
    if have:
        e = np.array([t.user_attrs["error"] for t in have])
        m = np.array([t.user_attrs["delay_margin"] for t in have])
        f = np.array([t.user_attrs["effort"] for t in have])
        front = _pareto_front(np.column_stack([e, -m, f]))
        ok = np.array([t in feasible for t in have])
        sc = ax.scatter(m[ok] * 1e3, e[ok], c=f[ok], s=22, cmap="viridis", label="feasible trials")
        ax.scatter(
            m[~ok] * 1e3,
            e[~ok],
            c=f[~ok],
            s=22,
            cmap="viridis",
            marker="x",
            label="infeasible trials",
        )
        ax.scatter(
            m[front] * 1e3,
            e[front],
            s=80,
            facecolors="none",
            edgecolors="C3",
            label="Pareto front (error, margin, effort)",
        )
        fig.colorbar(sc, ax=ax, label="control effort")
    if default and default.get("status") == "success" and "delay_margin" in default:
        ax.scatter(
            [default["delay_margin"] * 1e3],
            [default["error"]],
            marker="*",
            s=160,
            color="k",
            label="default design",
        )
    ax.scatter(
        [best.user_attrs["delay_margin"] * 1e3],
        [best.user_attrs["error"]],
        marker="D",
        s=60,
        color="C1",
        label="best feasible",
    )
    ax.set(
        xlabel="delay margin (ms)",
        ylabel="tracking error (mean over seeds)",
        yscale="log",
        title="tuning trials",
    )
    ax.legend(loc="best", fontsize="small")
    return save_figure(fig, path)
