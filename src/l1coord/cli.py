"""The ``l1coord`` command.

``l1coord list`` prints the registered scenarios; ``l1coord run ID`` runs one
and writes ``result.nc``, ``metrics.json`` and figures; ``l1coord sweep ID``
runs a parameter sweep and Monte Carlo study (see :mod:`l1coord.sweeps`);
``l1coord reproduce`` reruns every scenario into one report; ``l1coord export c ID``
writes a scenario's controller as C99 (see :mod:`l1coord.export`); ``l1coord agents ID``
runs a framework scenario with its agents in separate processes over Zenoh
(:mod:`l1coord.distributed`).  User errors (bad id,
key, value, file, an unwritable directory, a diverged run, a run too large
for the memory budget) end with a one-line message on standard error and a
non-zero exit status, never a traceback.  Ctrl-C (SIGINT) and SIGTERM stop a
run within about a second, remove its partial outputs, print one line and
exit with status 130 and 143.

Output: the summary on standard output holds scalars and short vectors only
(series and long tables are in the files the command writes); ``--json`` prints
it as one JSON object instead, ``--quiet`` prints nothing on success.  Progress
bars are drawn here, on standard error and only when it is a terminal, from the
``progress(done, total)`` callbacks of the library functions.
"""

from __future__ import annotations

import _thread
import argparse
import contextlib
import gc
import json
import os
import pathlib
import signal
import sys
import threading
import time

from ._budget import ENV_VAR as ENV_MAX_MEMORY
from ._budget import parse_size
from ._config import read_toml, shown, table
from .errors import ConfigError, L1CoordError, UnknownNameError, did_you_mean

__all__ = ["main", "parse_assignments", "load_config", "summary_metrics"]

EXIT_USAGE = 2
EXIT_FAILED = 1
EXIT_SIGINT = 128 + signal.SIGINT
EXIT_SIGTERM = 128 + signal.SIGTERM


class _Terminated(KeyboardInterrupt):
    """Raised by the SIGTERM handler: unwinds (and cleans up) like Ctrl-C."""


class _Signals:
    """SIGINT and SIGTERM handlers for one command; remembers the first signal.

    The first signal raises ``KeyboardInterrupt`` (``_Terminated`` for SIGTERM)
    where the main thread runs; later ones are ignored while that unwinds and
    cleans up.  If the exception is swallowed (raised inside a callback that C
    code calls, such as LLVM's during a Numba compile, which Python reports as
    "Exception ignored"), it is raised again at the next opportunity instead of
    printing a traceback.
    """

    def __init__(self):
        self.received: int | None = None
        self._retry = False
        self._in_hook = False
        self._old: dict = {}
        self._old_hook = None

    def _handle(self, signum, frame):
        if self.received is not None and not self._retry:
            return  # already unwinding: let the cleanup finish
        if self._in_hook:
            return  # raised in the hook it would be lost too; the retry thread tries again
        self._retry = False
        self.received = self.received or signum
        raise _Terminated() if self.received == signal.SIGTERM else KeyboardInterrupt()

    def _interrupt_until_raised(self):
        # raise it again from outside the hook: interrupt the main thread until the
        # handler has raised there (a delivery that found the main thread still in the
        # hook, a slow thread start on a loaded machine, is tried again)
        while self._retry:
            time.sleep(0.005)
            if self._retry and not self._in_hook:
                _thread.interrupt_main(self.received)

    def _unraisable(self, info):
        if self.received is not None and isinstance(info.exc_value, KeyboardInterrupt):
            self._in_hook = True  # swallowed by a C caller
            self._retry = True
            threading.Thread(target=self._interrupt_until_raised, daemon=True).start()
            self._in_hook = False
            return
        self._old_hook(info)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
            self._old_hook = sys.unraisablehook
            sys.unraisablehook = self._unraisable
        return self

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        if self._old_hook is not None:
            sys.unraisablehook = self._old_hook
        return False


#: Longest list the summary prints; longer ones are only in the written files.
MAX_VECTOR = 8
#: Longest table the summary prints; longer ones are only in the written files.
MAX_TABLE_ROWS = 20


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(EXIT_USAGE, f"l1coord: error: {message}\n")


def parse_assignments(items: list[str]) -> dict[str, str]:
    """``["k=80", "T_s=1e-4"]`` -> ``{"k": "80", "T_s": "1e-4"}``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"argument --set: expected key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def load_config(path: str) -> dict:
    """Parameter values from a TOML file: top-level keys, or a ``[params]`` table, and ``seed``."""
    data = read_toml(path)
    params = dict(table(path, "params", data.pop("params"))) if "params" in data else {}
    for key, val in data.items():
        if isinstance(val, dict):
            raise ConfigError(
                f"config file {str(path)!r}: key {shown(key)}: unexpected table; "
                "use top-level keys or a [params] table"
            )
        if key in params:
            raise ConfigError(
                f"config file {str(path)!r}: key {shown(key)}: given both at the "
                "top level and in [params]"
            )
        params[key] = val
    return params


def _cmd_list(args) -> int:
    from . import scenarios

    rows = [
        (
            s.id,
            s.title,
            f"ch. {s.chapter}" + (f", fig. {', '.join(s.figures)}" if s.figures else ""),
            s.reproduces,
        )
        for s in (scenarios.get(i) for i in scenarios.ids())
    ]
    width = max(len(r[0]) for r in rows)
    for sid, title, where, what in rows:
        print(f"{sid:<{width}}  {title}")
        print(f"{'':<{width}}  reproduces {where}: {what}")
    return 0


# ------------------------------------------------------------------------ summaries
def _is_scalar(value) -> bool:
    import numpy as np

    return value is None or isinstance(value, (bool, int, float, str, np.generic))


def summary_metrics(metrics: dict, max_vector: int = MAX_VECTOR) -> tuple[dict, int]:
    """The metrics a summary shows: scalars and vectors of at most ``max_vector`` scalars.

    Parameters
    ----------
    metrics : dict
        A scenario's metrics (nested dicts, scalars, lists).
    max_vector : int
        Longest list kept.

    Returns
    -------
    (dict, int)
        The metrics with the same nesting, longer lists, arrays and empty tables
        left out, and the number of entries left out.
    """
    left_out = 0

    def keep(value):
        nonlocal left_out
        if isinstance(value, dict):
            out = {}
            for k, v in value.items():
                kept = keep(v)
                if kept is not _DROP:
                    out[str(k)] = kept
            return out if out or not value else _DROP
        if _is_scalar(value):
            return value
        if (
            isinstance(value, (list, tuple))
            and len(value) <= max_vector
            and all(_is_scalar(v) for v in value)
        ):
            return list(value)
        left_out += 1
        return _DROP

    kept = keep(dict(metrics))
    return ({} if kept is _DROP else kept), left_out


_DROP = object()


def _format_metric(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format_metric(v) for v in value) + "]"
    return str(value)


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, val in tree.items():
        if isinstance(val, dict):
            flat.update(_flatten(val, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = val
    return flat


def _is_table(value) -> bool:
    """A dict of dicts (e.g. one column per tracker) prints as a table."""
    return (
        isinstance(value, dict)
        and len(value) > 1
        and all(isinstance(v, dict) and v for v in value.values())
    )


def _metric_lines(metrics: dict) -> list[str]:
    lines = []
    flat = _flatten({k: v for k, v in metrics.items() if not _is_table(v)})
    width = max((len(k) for k in flat), default=0)
    for key, val in flat.items():
        lines.append(f"  {key:<{width}}  {_format_metric(val)}")
    for key, tab in metrics.items():
        if not _is_table(tab):
            continue
        cols = list(tab)
        cells = {c: _flatten(tab[c]) for c in cols}
        rows = list(dict.fromkeys(r for c in cols for r in cells[c]))
        text = {
            c: [_format_metric(cells[c][r]) if r in cells[c] else "-" for r in rows] for c in cols
        }
        w0 = max(len(r) for r in rows)
        ws = {c: max([len(c)] + [len(s) for s in text[c]]) for c in cols}
        lines.append(f"  {key}:")
        lines.append("    " + " " * w0 + "".join(f"  {c:>{ws[c]}}" for c in cols))
        for i, r in enumerate(rows):
            lines.append(f"    {r:<{w0}}" + "".join(f"  {text[c][i]:>{ws[c]}}" for c in cols))
    return lines


def _summary(outcome, paths, elapsed) -> str:
    lines = [
        f"scenario {outcome.spec.id}: {outcome.status}"
        + (f" ({outcome.message})" if outcome.message else "")
    ]
    shown, left_out = summary_metrics(outcome.metrics)
    lines += _metric_lines(shown)
    t = outcome.timing
    lines.append(
        f"  compile {t.get('compile_s', 0):.2f} s, simulate {t.get('simulate_s', 0):.2f} s,"
        f" total {elapsed:.2f} s"
    )
    where = paths["metrics.json"].parent
    lines.append(
        f"  wrote {len(paths)} files under {where}"
        + (
            f" ({left_out} longer entries only in metrics.json; series over time in result.nc)"
            if left_out
            else "; time series in result.nc"
        )
    )
    return "\n".join(lines)


def _run_json(outcome, paths, elapsed) -> dict:
    shown, left_out = summary_metrics(outcome.metrics)
    where = paths["metrics.json"].parent
    t = outcome.timing
    return {
        "scenario": outcome.spec.id,
        "status": outcome.status,
        "message": outcome.message,
        "seed": outcome.seed,
        "metrics": shown,
        "left_out": left_out,
        "timing": {
            "compile_s": t.get("compile_s", 0.0),
            "simulate_s": t.get("simulate_s", 0.0),
            "total_s": elapsed,
        },
        "out_dir": str(where),
        "files": sorted(str(pathlib.Path(p).relative_to(where)) for p in paths.values()),
    }


def _print_json(doc: dict) -> None:
    from .scenarios.outputs import to_jsonable

    print(json.dumps(to_jsonable(doc), allow_nan=False))


class _Bar:
    """A tqdm bar on standard error fed by a library's ``progress(done, total)`` callback.

    A callback whose ``total`` changes or whose ``done`` goes back starts a new bar.
    """

    #: Seconds before a bar appears (short runs draw none).
    delay = 0.5

    def __init__(self, desc: str, unit: str):
        self.desc, self.unit, self._bar = desc, unit, None

    def __call__(self, done: int, total: int) -> None:
        from tqdm import tqdm

        bar = self._bar
        if bar is None or bar.total != total or done < bar.n:
            self.close()
            bar = self._bar = tqdm(
                total=total,
                desc=self.desc,
                unit=self.unit,
                file=sys.stderr,
                leave=False,
                delay=self.delay,
                smoothing=0.1,
            )
        bar.update(done - bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _progress(args, desc: str, unit: str) -> _Bar | None:
    """A progress bar for the command, or None: with --quiet or --json, or off a terminal."""
    if args.quiet or args.json or not sys.stderr.isatty():
        return None
    return _Bar(desc, unit)


def _figure_workers(figures: bool):
    """Figure workers (two, one per core up to two), started before the run simulates."""
    if not figures:
        return contextlib.nullcontext()
    from .plotting.workers import render_workers

    return render_workers(max(1, min(2, os.cpu_count() or 1)))


def _spec_of(args):
    """The scenario of ``args.scenario`` with ``--config`` and ``--set`` applied, and the
    seed."""
    from . import scenarios

    spec = scenarios.get(args.scenario)
    overrides = {}
    seed = args.seed
    if args.config:
        cfg = load_config(args.config)
        if "seed" in cfg:
            seed = cfg.pop("seed") if seed is None else seed
        for key in cfg:
            if key not in spec.params:
                raise ConfigError(
                    f"config file {args.config!r}: key {shown(key)}: scenario "
                    f"{spec.id!r} has no such parameter"
                    f"{did_you_mean(key, spec.params)}"
                )
        overrides.update(cfg)
    overrides.update(parse_assignments(args.set or []))
    return spec.replace(**overrides), seed


def _cmd_run(args) -> int:
    from . import scenarios
    from .scenarios.outputs import locked_output_dir

    t0 = time.perf_counter()
    spec, seed = _spec_of(args)
    out = pathlib.Path(args.out or os.path.join("runs", spec.id))
    bar = _progress(args, spec.id, "step")
    with locked_output_dir(out), _figure_workers(not args.no_figures):
        try:  # the output directory's lock refuses a second run into it
            outcome = scenarios.run(spec, seed, progress=bar)
        finally:
            if bar is not None:
                bar.close()
        paths = scenarios.write_outputs(outcome, out, figures=not args.no_figures)
    if args.json:
        _print_json(_run_json(outcome, paths, time.perf_counter() - t0))
    elif not args.quiet:
        print(_summary(outcome, paths, time.perf_counter() - t0))
    if outcome.status != "success":
        print(f"l1coord: error: {outcome.message or outcome.status}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def _cmd_agents(args) -> int:
    from . import scenarios
    from .distributed import Cluster
    from .distributed.scenario import check_scenario, distributed_metrics, run_scenario
    from .scenarios.outputs import locked_output_dir

    t0 = time.perf_counter()
    spec, seed = _spec_of(args)
    check_scenario(spec, seed, args.processes)  # before any process starts
    cluster = Cluster(
        args.processes,
        clock=args.clock,
        connect=args.connect or (),
        listen=args.listen,
        fault_timeout=args.fault_timeout,
        restart=args.restart,
    )
    out = pathlib.Path(args.out or os.path.join("runs", spec.id + "-agents"))
    with locked_output_dir(out), _figure_workers(not args.no_figures), cluster:
        outcome, results = run_scenario(spec, seed, cluster)
        extra = distributed_metrics(outcome, results)
        paths = scenarios.write_outputs(
            outcome, out, figures=not args.no_figures, extra_metrics=extra
        )
    if args.json:
        doc = _run_json(outcome, paths, time.perf_counter() - t0)
        doc["distributed"] = {k: v for k, v in extra["distributed"].items() if k != "per_tracker"}
        _print_json(doc)
    elif not args.quiet:
        print(_summary(outcome, paths, time.perf_counter() - t0))
        d = extra["distributed"]
        print(
            f"  agents in {d['processes']} processes ({d['clock']} clock); "
            f"largest lag behind the wall clock {d['max_lag_s']:.3g} s; "
            f"{len(d['events'])} fault events"
        )
    if outcome.status != "success":
        print(f"l1coord: error: {outcome.message or outcome.status}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def _cmd_sweep(args) -> int:
    from . import scenarios
    from .sweeps import SweepSpec, load_sweep_config, parse_grid_values, run_sweep
    from .sweeps.study import format_table, theorem_233_curves, theorem_233_table

    cfg = load_sweep_config(args.config) if args.config else {}
    scenario_id = args.scenario or cfg.get("scenario")
    if not scenario_id:
        raise ConfigError(
            "argument scenario: expected a scenario id (or 'scenario' in --config), got none"
        )
    if args.scenario and cfg.get("scenario") and cfg["scenario"] != args.scenario:
        raise ConfigError(
            f"config file {args.config!r}: key 'scenario': {cfg['scenario']!r} "
            f"differs from the command line's {args.scenario!r}"
        )
    base = scenarios.get(scenario_id)
    grid = dict(cfg.get("grid", {}))
    for item in args.grid or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"argument --grid: expected key=v1,v2,..., got {item!r}")
        if key not in base.params:
            raise UnknownNameError(
                f"argument --grid: scenario {base.id!r} has no parameter "
                f"{shown(key)}{did_you_mean(key, base.params)}"
            )
        grid[key] = parse_grid_values(key, text, base.params[key].kind)
    params = dict(cfg.get("params", {}))
    params.update(parse_assignments(args.set or []))
    seeds = args.seeds if args.seeds is not None else cfg.get("seeds", 0)
    base_seed = args.base_seed if args.base_seed is not None else cfg.get("base_seed", 0)
    sweep = SweepSpec(
        scenario=scenario_id,
        grid=grid,
        seeds=seeds,
        base_seed=base_seed,
        nominal=bool(args.nominal or cfg.get("nominal", False)),
        params=params,
    )
    out = pathlib.Path(args.out or os.path.join("runs", f"sweep-{sweep.scenario}"))
    executor = args.executor or "auto"
    bar = _progress(args, f"sweep {sweep.scenario}", "run")
    try:
        result = run_sweep(
            sweep,
            out,
            executor=executor,
            scheduler=args.scheduler,
            n_workers=args.workers,
            batch_size=args.batch_size,
            fmt=args.format,
            progress=bar,
            figures=not args.no_figures,
        )
    finally:
        if bar is not None:
            bar.close()
    if args.json:
        _print_json(
            {
                "scenario": sweep.scenario,
                "n_runs": result.n_runs,
                "n_run_now": result.n_runs - result.n_skipped,
                "n_skipped": result.n_skipped,
                "n_failed": result.n_failed,
                "executor": result.executor,
                "n_tasks": result.n_tasks,
                "batch_size": result.batch_size,
                "elapsed_s": result.elapsed_s,
                "path": str(result.path),
                "files": {k: str(v) for k, v in result.extra_files.items()},
            }
        )
    elif not args.quiet:
        ran = result.n_runs - result.n_skipped
        print(
            f"sweep {sweep.scenario}: {result.n_runs} runs ({ran} run now, "
            f"{result.n_skipped} already stored), {result.n_failed} not successful; "
            f"executor {result.executor}, {result.n_tasks} tasks of up to "
            f"{result.batch_size} runs, {result.elapsed_s:.1f} s"
        )
        print(f"  wrote {result.path}")
        for path in result.extra_files.values():
            print(f"  wrote {path}")
        if "theorem_2_3_3.csv" in result.extra_files:
            header, rows = theorem_233_table(theorem_233_curves(result.dataset))
            if len(rows) <= MAX_TABLE_ROWS:
                print(
                    "Theorem 2.3.3: mean over seeds of the worst-channel max |y - y_des| "
                    "after the transient"
                )
                print(format_table(header, rows))
            else:
                print(
                    f"Theorem 2.3.3: {len(rows)} rows in {result.extra_files['theorem_2_3_3.csv']}"
                )
    return 0


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    out = pathlib.Path(args.out or "report")
    bar = _progress(args, "reproduce", "scenario")
    try:
        report = reproduce(
            out, quick=args.quick, only=args.only, progress=bar, cache=not args.no_cache
        )
    finally:
        if bar is not None:
            bar.close()
    failed = [c for c in report.checks if not c.passed]
    if args.json:
        _print_json(
            {
                "scenarios": [s.scenario for s in report.scenarios],
                "n_checks": len(report.checks),
                "n_failed": len(failed),
                "passed": report.passed,
                "quick": report.quick,
                "report": str(out / "index.html"),
                "failed": [
                    {"scenario": c.scenario, "description": c.description, "measured": c.measured}
                    for c in failed
                ],
            }
        )
    elif not args.quiet:
        print(
            f"reproduced {len(report.scenarios)} scenarios: {len(report.checks)} checks, "
            f"{len(failed)} failed; report: {out / 'index.html'}"
        )
        for c in failed:
            print(f"  FAILED {c.scenario}: {c.description} (measured {c.measured})")
    if failed:
        print(
            f"l1coord: error: {len(failed)} of {len(report.checks)} expected properties "
            f"failed; see {out / 'index.html'}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return 0


def _export_target(args):
    """The scenario spec named by ``args.target``: a scenario id, or a TOML config file
    whose key ``scenario`` names it (its other keys are parameter values)."""
    from . import scenarios

    target = args.target
    overrides = {}
    path = pathlib.Path(target)
    if target.endswith(".toml") or path.is_file():
        cfg = load_config(target)
        scenario_id = cfg.pop("scenario", None)
        if not isinstance(scenario_id, str):
            raise ConfigError(
                f"config file {target!r}: key 'scenario': expected the id of the scenario "
                f"whose controller to export, got {scenario_id!r}"
            )
        cfg.pop("seed", None)
        spec = scenarios.get(scenario_id)
        for key in cfg:
            if key not in spec.params:
                raise ConfigError(
                    f"config file {target!r}: key {shown(key)}: scenario "
                    f"{spec.id!r} has no such parameter{did_you_mean(key, spec.params)}"
                )
        overrides.update(cfg)
    else:
        spec = scenarios.get(target)
    overrides.update(parse_assignments(args.set or []))
    return spec.replace(**overrides)


def _cmd_export(args) -> int:
    from .export import to_c
    from .export.designs import scenario_design

    spec = _export_target(args)
    design = scenario_design(spec)
    out = pathlib.Path(args.out or os.path.join("runs", f"export-{spec.id}"))
    changed = {k: v for k, v in spec.values.items() if v != spec.params[k].default}
    info = {"scenario": spec.id, **{f"{k} (set)": v for k, v in changed.items()}}
    export = to_c(
        design.controller,
        design.h,
        precision=args.precision,
        prefix=args.prefix,
        design=info,
    )
    doc = {
        "scenario": spec.id,
        "precision": export.precision,
        "h": export.h,
        "T_s": export.T_s,
        "files": {},
    }
    if args.check:
        from .export.check import closed_loop, deviation
        from .sim import simulate

        res = simulate(
            design.plant,
            design.controller,
            design.reference,
            t_final=design.t_final,
            h=design.h,
            method=design.method,
            max_memory=None,
        )
        loop = closed_loop(
            export, design.plant, design.reference, t_final=design.t_final, method=design.method
        )
        doc["deviation_u"] = deviation(loop["u"], res["u"])
        doc["deviation_y"] = deviation(loop["y"], res["y"])
    paths = export.write(out)
    doc["files"] = {k: str(v) for k, v in paths.items()}
    failed = args.check and export.precision == "double" and not doc["deviation_u"] <= 1e-12
    if args.json:
        _print_json(doc)
    elif not args.quiet:
        print(
            f"{spec.id}: exported {type(design.controller).__name__} as C99 ({export.precision}), "
            f"step every h = {export.h!r} s, adaptation every T_s = {export.T_s!r} s"
        )
        if args.check:
            print(
                f"  closed loop against the simulation over {design.t_final:g} s: "
                f"max |u_C - u_sim| / max |u_sim| = {doc['deviation_u']:.3g}, "
                f"y: {doc['deviation_y']:.3g}"
            )
        print(f"  wrote {', '.join(doc['files'].values())}")
    if failed:
        print(
            "l1coord: error: the exported controller differs from the simulation "
            f"(relative deviation {doc['deviation_u']:.3g} > 1e-12)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return 0


def _output_flags(parser: argparse.ArgumentParser, quiet_help: str) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--quiet", action="store_true", help=quiet_help)
    group.add_argument(
        "--json",
        action="store_true",
        help="print the summary as one JSON object on standard output (no progress bar)",
    )


def _cmd_tune(args) -> int:
    from .tune import tune

    out = pathlib.Path(args.out or os.path.join("runs", f"tune-{args.scenario}"))
    res = tune(
        args.scenario,
        args.param or [],
        out,
        n_trials=args.trials,
        seeds=args.seeds,
        base_seed=args.base_seed,
        constraints=args.constraint or [],
        w_effort=args.w_effort,
        w_hf=args.w_hf,
        fixed=parse_assignments(args.set or []),
        executor=args.executor or "auto",
        scheduler=args.scheduler,
        n_workers=args.workers,
        sampler_seed=args.sampler_seed,
        progress=_progress(args, f"tune {args.scenario}", "trial"),
    )
    if args.json:
        print(
            json.dumps(
                {
                    "best_params": res.best_params,
                    "best": res.best,
                    "default": res.default,
                    "error_ratio_best_to_default": res.ratio(),
                    "n_trials": res.n_trials,
                    "n_feasible": res.n_feasible,
                    "files": {k: str(v) for k, v in res.files.items()},
                },
                default=float,
            )
        )
    elif not args.quiet:
        best = ", ".join(f"{k} = {v:.6g}" for k, v in res.best_params.items())
        print(f"{args.scenario}: best of {res.n_trials} trials ({res.n_feasible} feasible): {best}")
        print(
            f"  tracking error {res.best['error']:.6g}, delay margin "
            f"{res.best.get('delay_margin', float('nan')):.6g} s, objective "
            f"{res.best['objective']:.6g}"
        )
        if res.ratio() is not None:
            d = res.default
            print(
                f"  default design: error {d['error']:.6g}, delay margin "
                f"{d.get('delay_margin', float('nan')):.6g} s; error ratio best/default "
                f"{res.ratio():.4g}"
            )
        print(f"  wrote {', '.join(str(p) for p in res.files.values())}")
    return 0


def _max_memory_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--max-memory",
        metavar="SIZE",
        help="refuse a run whose recorded signals need more memory than SIZE "
        "(e.g. 2G, 500M; default: half the available memory)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="l1coord",
        description="L1 adaptive control and multi-agent "
        "coordination: run the dissertation's scenarios.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p_list = sub.add_parser("list", help="list the registered scenarios")
    p_list.set_defaults(func=_cmd_list)
    p_run = sub.add_parser("run", help="run one scenario and write its outputs")
    p_run.add_argument("scenario", help="scenario id (see 'l1coord list')")
    p_run.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)"
    )
    p_run.add_argument("--config", metavar="FILE.toml", help="parameter values from a TOML file")
    p_run.add_argument("--out", metavar="DIR", help="output directory (default runs/ID)")
    p_run.add_argument(
        "--seed",
        type=int,
        default=None,
        help="draw the uncertain parameters from this seed (default: nominal)",
    )
    p_run.add_argument("--no-figures", action="store_true", help="skip the figures")
    _output_flags(p_run, "print nothing on success")
    _max_memory_flag(p_run)
    p_run.set_defaults(func=_cmd_run)
    p_ag = sub.add_parser(
        "agents",
        help="run a framework scenario with its agents in separate processes over Zenoh",
    )
    p_ag.add_argument("scenario", help="scenario id of chapters 4, 6, 7 or 8")
    p_ag.add_argument(
        "--processes", type=int, required=True, metavar="P", help="number of agent processes"
    )
    p_ag.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)"
    )
    p_ag.add_argument("--config", metavar="FILE.toml", help="parameter values from a TOML file")
    p_ag.add_argument("--out", metavar="DIR", help="output directory (default runs/ID-agents)")
    p_ag.add_argument("--seed", type=int, default=None, help="draw the uncertain parameters")
    p_ag.add_argument(
        "--clock",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="logical lock-step time (default; equals 'l1coord run') or the wall clock",
    )
    p_ag.add_argument(
        "--connect",
        action="append",
        metavar="tcp/HOST:PORT",
        help="a further endpoint every process connects to, e.g. a Zenoh router (repeatable)",
    )
    p_ag.add_argument(
        "--listen",
        metavar="tcp/HOST:PORT",
        help="the recorder's endpoint (default: a free port on 127.0.0.1)",
    )
    p_ag.add_argument(
        "--fault-timeout",
        type=float,
        default=None,
        metavar="S",
        help="real-time clock: drop an agent silent this long (default 5 T_c)",
    )
    p_ag.add_argument(
        "--restart",
        type=int,
        default=0,
        metavar="N",
        help="real-time clock: start a dead agent process again, up to N times per process; "
        "it resumes from its agents' last published ideal states (default 0)",
    )
    p_ag.add_argument("--no-figures", action="store_true", help="skip the figures")
    _output_flags(p_ag, "print nothing on success")
    p_ag.set_defaults(func=_cmd_agents)
    p_rep = sub.add_parser(
        "reproduce",
        help="rerun every dissertation scenario and write a browsable report (DIR/index.html)",
    )
    p_rep.add_argument(
        "--quick",
        action="store_true",
        help="shorter horizons and fewer agents (a few minutes in all)",
    )
    p_rep.add_argument("--out", metavar="DIR", help="output directory (default report)")
    p_rep.add_argument(
        "--only",
        metavar="PATTERN",
        help="scenario ids matching a glob (ch6-*) or containing a substring",
    )
    p_rep.add_argument(
        "--no-cache",
        action="store_true",
        help="with --quick: run every scenario again instead of reusing the runs cached in "
        "$L1COORD_RUN_CACHE (default ~/.cache/l1coord/runs)",
    )
    _output_flags(p_rep, "no progress bar or summary")
    _max_memory_flag(p_rep)
    p_rep.set_defaults(func=_cmd_reproduce)
    p_sw = sub.add_parser("sweep", help="parameter sweep and Monte Carlo study of a scenario")
    p_sw.add_argument("scenario", nargs="?", help="scenario id (or 'scenario' in --config)")
    p_sw.add_argument(
        "--grid",
        action="append",
        metavar="KEY=V1,V2,...",
        help="grid axis (repeatable); tuple parameters separate values by ';'",
    )
    p_sw.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="Monte Carlo seeds per grid point (0: the nominal plant once)",
    )
    p_sw.add_argument(
        "--base-seed", type=int, default=None, help="base of the SeedSequence streams (default 0)"
    )
    p_sw.add_argument(
        "--nominal",
        action="store_true",
        help="run the nominal plant (seed None) once per grid point",
    )
    p_sw.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="fixed override at every point (repeatable)",
    )
    p_sw.add_argument(
        "--config",
        metavar="FILE.toml",
        help="sweep from a TOML file: scenario, seeds, [grid], [params]",
    )
    p_sw.add_argument("--out", metavar="DIR", help="output directory (default runs/sweep-ID)")
    p_sw.add_argument(
        "--format",
        choices=("netcdf", "zarr"),
        default="netcdf",
        help="result format (zarr needs 'pip install zarr')",
    )
    p_sw.add_argument(
        "--executor",
        choices=("local", "cluster", "serial"),
        default=None,
        help="local Dask cluster (default), an existing cluster, or serial",
    )
    p_sw.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="run on this Dask scheduler (default $DASK_SCHEDULER_ADDRESS)",
    )
    p_sw.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes of the local cluster (default: one per core)",
    )
    p_sw.add_argument(
        "--batch-size",
        type=int,
        default=None,
        help="runs per task (default: automatic; 1: one task per run)",
    )
    p_sw.add_argument("--no-figures", action="store_true", help="skip the figures")
    _output_flags(p_sw, "no progress bar, no summary")
    _max_memory_flag(p_sw)
    p_sw.set_defaults(func=_cmd_sweep)
    p_ex = sub.add_parser("export", help="export a scenario's designed controller as code")
    ex_sub = p_ex.add_subparsers(dest="language", required=True, parser_class=_Parser)
    p_exc = ex_sub.add_parser(
        "c", help="C99 header, source and example_main.c (see docs/export.md)"
    )
    p_exc.add_argument(
        "target",
        metavar="SCENARIO|CONFIG",
        help="scenario id (ch2-mimo, l1-state-feedback) or a TOML file with 'scenario = ID' "
        "and parameter values",
    )
    p_exc.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)"
    )
    p_exc.add_argument("--out", metavar="DIR", help="output directory (default runs/export-ID)")
    p_exc.add_argument(
        "--precision", choices=("double", "float"), default="double", help="C type of reals"
    )
    p_exc.add_argument("--prefix", default="l1c", help="prefix of the C names and files")
    p_exc.add_argument(
        "--check",
        action="store_true",
        help="compile the code and run it in closed loop against the scenario's simulation",
    )
    _output_flags(p_exc, "print nothing on success")
    p_exc.set_defaults(func=_cmd_export)
    p_tu = sub.add_parser("tune", help="search a scenario's design parameters (Optuna TPE)")
    p_tu.add_argument("scenario", help="scenario id (ch2-mimo, l1-state-feedback)")
    p_tu.add_argument(
        "--param",
        action="append",
        metavar="NAME=LOW:HIGH[:log]",
        help="searched parameter and its range (repeatable)",
    )
    p_tu.add_argument(
        "--constraint",
        action="append",
        metavar="delay_margin>=S|l1_condition",
        help="constraint (repeatable); delay_margin>=default: the default design's margin",
    )
    p_tu.add_argument("--trials", type=int, default=60, help="trials of the study (default 60)")
    p_tu.add_argument(
        "--seeds", type=int, default=4, help="Monte Carlo seeds per trial (0: the nominal plant)"
    )
    p_tu.add_argument("--base-seed", type=int, default=0, help="base of the seed streams")
    p_tu.add_argument(
        "--w-effort", type=float, default=0.0, help="weight of the control effort in the objective"
    )
    p_tu.add_argument(
        "--w-hf",
        type=float,
        default=0.0,
        help="weight of the high-frequency content of u in the objective",
    )
    p_tu.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="fixed override in every trial (repeatable)",
    )
    p_tu.add_argument(
        "--out", metavar="DIR", help="study directory, resumed on rerun (default runs/tune-ID)"
    )
    p_tu.add_argument(
        "--executor",
        choices=("local", "cluster", "serial"),
        default=None,
        help="local Dask cluster (default), an existing cluster, or serial",
    )
    p_tu.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="evaluate on this Dask scheduler",
    )
    p_tu.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local cluster workers, trials in flight at once (default: one per core)",
    )
    p_tu.add_argument("--sampler-seed", type=int, default=0, help="seed of the TPE sampler")
    _output_flags(p_tu, "no progress bar, no summary")
    p_tu.set_defaults(func=_cmd_tune)
    return parser


def _interrupted(signum: int | None, command: bool) -> int:
    if signum == signal.SIGTERM:
        print("l1coord: terminated (SIGTERM); partial outputs removed", file=sys.stderr)
        code = EXIT_SIGTERM
    else:
        print("l1coord: interrupted; partial outputs removed", file=sys.stderr)
        code = EXIT_SIGINT
    if command:  # the outputs are cleaned up: skip the seconds of interpreter teardown
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def main(argv: list[str] | None = None) -> int:
    """Run the command ``argv`` (default ``sys.argv[1:]``) and return its exit status.

    Run as the command (``argv=None``), an interrupted process exits at once
    after its cleanup (status 130 for SIGINT, 143 for SIGTERM), and a finished
    one exits without the interpreter's final traversals of its whole heap by
    the garbage collector.
    """
    command = argv is None
    try:
        return _main(argv, command)
    finally:
        if command:
            _freeze_heap()


def _freeze_heap() -> None:
    """Move every live object out of reach of the cyclic garbage collector.

    Called when the command has finished and the process is about to exit.  The
    interpreter runs full collections while it shuts down; with Numba, LLVM,
    SciPy, SymPy and xarray loaded the heap holds millions of long-lived objects,
    and traversing them took one to several seconds after the last output line.
    The command's files are written and closed by now; atexit handlers still
    run and objects freed by reference counting are still finalized, only
    reference cycles left at exit are not collected (which the interpreter
    does not promise to do at exit anyway).
    """
    gc.disable()
    gc.freeze()


def _main(argv: list[str] | None, command: bool) -> int:
    with _Signals() as signals:
        env_before = os.environ.get(ENV_MAX_MEMORY)
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            if getattr(args, "max_memory", None) is not None:  # read by every simulator
                os.environ[ENV_MAX_MEMORY] = str(parse_size("--max-memory", args.max_memory))
            return args.func(args)
        except SystemExit:
            raise
        except KeyboardInterrupt as exc:
            return _interrupted(
                signal.SIGTERM if isinstance(exc, _Terminated) else signal.SIGINT, command
            )
        except BaseException as exc:
            # a signal can surface as another error, e.g. when it lands while a C
            # extension is importing: the signal is the cause, report it
            if signals.received is not None:
                return _interrupted(signals.received, command)
            if isinstance(exc, UnknownNameError):
                print(f"l1coord: error: {exc}", file=sys.stderr)
                return EXIT_USAGE
            if isinstance(exc, L1CoordError):
                print(f"l1coord: error: {exc}", file=sys.stderr)
                return EXIT_FAILED if not isinstance(exc, ValueError | TypeError) else EXIT_USAGE
            if isinstance(exc, MemoryError):
                print(
                    f"l1coord: error: out of memory ({exc or 'allocation failed'}); record "
                    "fewer samples (a larger record_every) or a shorter t_final",
                    file=sys.stderr,
                )
                return EXIT_FAILED
            raise
        finally:
            if env_before is None:
                os.environ.pop(ENV_MAX_MEMORY, None)
            else:
                os.environ[ENV_MAX_MEMORY] = env_before


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
