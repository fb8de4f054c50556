"""The ``l1coord`` command.

``l1coord list`` prints the registered scenarios; ``l1coord run ID`` runs one
and writes ``result.nc``, ``metrics.json`` and figures; ``l1coord sweep ID``
runs a parameter sweep and Monte Carlo study (see :mod:`l1coord.sweeps`);
``l1coord reproduce`` reruns every scenario into one report.  User errors (bad id,
key, value, file, an unwritable directory, a diverged run) end with a
one-line message on standard error and a non-zero exit status, never a
traceback.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time
import tomllib

from .errors import ConfigError, L1CoordError, UnknownNameError, did_you_mean

__all__ = ["main", "parse_assignments", "load_config"]

EXIT_USAGE = 2
EXIT_FAILED = 1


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
    p = pathlib.Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file {path!r}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"config file {path!r}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path!r}: not valid TOML ({exc})") from None
    params = dict(data.pop("params", {}))
    for key, val in data.items():
        if isinstance(val, dict):
            raise ConfigError(f"config file {path!r}: key {key!r}: unexpected table; use "
                              "top-level keys or a [params] table")
        params[key] = val
    return params


def _cmd_list(args) -> int:
    from . import scenarios

    rows = [(s.id, s.title, f"ch. {s.chapter}" + (f", fig. {', '.join(s.figures)}"
                                                   if s.figures else ""), s.reproduces)
            for s in (scenarios.get(i) for i in scenarios.ids())]
    width = max(len(r[0]) for r in rows)
    for sid, title, where, what in rows:
        print(f"{sid:<{width}}  {title}")
        print(f"{'':<{width}}  reproduces {where}: {what}")
    return 0


def _format_metric(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format_metric(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{...}"
    return str(value)


def _summary(outcome, paths, elapsed) -> str:
    lines = [f"scenario {outcome.spec.id}: {outcome.status}"
             + (f" ({outcome.message})" if outcome.message else "")]
    flat = {}
    for key, val in outcome.metrics.items():
        if isinstance(val, dict):
            for k2, v2 in val.items():
                if not isinstance(v2, dict):
                    flat[f"{key}.{k2}"] = v2
        else:
            flat[key] = val
    width = max((len(k) for k in flat), default=0)
    for key, val in flat.items():
        lines.append(f"  {key:<{width}}  {_format_metric(val)}")
    t = outcome.timing
    lines.append(f"  compile {t.get('compile_s', 0):.2f} s, simulate {t.get('simulate_s', 0):.2f} s,"
                 f" total {elapsed:.2f} s")
    lines.append(f"  wrote {len(paths)} files under {paths['metrics.json'].parent}")
    return "\n".join(lines)


def _cmd_run(args) -> int:
    from . import scenarios
    from .scenarios.outputs import locked_output_dir

    t0 = time.perf_counter()
    spec = scenarios.get(args.scenario)
    overrides = {}
    seed = args.seed
    if args.config:
        cfg = load_config(args.config)
        if "seed" in cfg:
            seed = cfg.pop("seed") if seed is None else seed
        for key in cfg:
            if key not in spec.params:
                raise ConfigError(f"config file {args.config!r}: key {key!r}: scenario "
                                  f"{spec.id!r} has no such parameter"
                                  f"{did_you_mean(key, spec.params)}")
        overrides.update(cfg)
    overrides.update(parse_assignments(args.set or []))
    spec = spec.replace(**overrides)
    out = pathlib.Path(args.out or os.path.join("runs", spec.id))
    with locked_output_dir(out):  # refuses a second run into the same directory
        outcome = scenarios.run(spec, seed)
        paths = scenarios.write_outputs(outcome, out, figures=not args.no_figures)
    if not args.quiet:
        print(_summary(outcome, paths, time.perf_counter() - t0))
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
        raise ConfigError("argument scenario: expected a scenario id (or 'scenario' in "
                          "--config), got none")
    if args.scenario and cfg.get("scenario") and cfg["scenario"] != args.scenario:
        raise ConfigError(f"config file {args.config!r}: key 'scenario': {cfg['scenario']!r} "
                          f"differs from the command line's {args.scenario!r}")
    base = scenarios.get(scenario_id)
    grid = dict(cfg.get("grid", {}))
    for item in args.grid or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"argument --grid: expected key=v1,v2,..., got {item!r}")
        if key not in base.params:
            raise UnknownNameError(f"argument --grid: scenario {base.id!r} has no parameter "
                                   f"{key!r}{did_you_mean(key, base.params)}")
        grid[key] = parse_grid_values(key, text, base.params[key].kind)
    params = dict(cfg.get("params", {}))
    params.update(parse_assignments(args.set or []))
    seeds = args.seeds if args.seeds is not None else cfg.get("seeds", 0)
    base_seed = args.base_seed if args.base_seed is not None else cfg.get("base_seed", 0)
    sweep = SweepSpec(scenario=scenario_id, grid=grid, seeds=seeds, base_seed=base_seed,
                      nominal=bool(args.nominal or cfg.get("nominal", False)), params=params)
    out = pathlib.Path(args.out or os.path.join("runs", f"sweep-{sweep.scenario}"))
    executor = args.executor or "auto"
    result = run_sweep(sweep, out, executor=executor, scheduler=args.scheduler,
                       n_workers=args.workers, batch_size=args.batch_size, fmt=args.format,
                       progress=not args.quiet, figures=not args.no_figures)
    if not args.quiet:
        ran = result.n_runs - result.n_skipped
        print(f"sweep {sweep.scenario}: {result.n_runs} runs ({ran} run now, "
              f"{result.n_skipped} already stored), {result.n_failed} not successful; "
              f"executor {result.executor}, {result.n_tasks} tasks of up to "
              f"{result.batch_size} runs, {result.elapsed_s:.1f} s")
        print(f"  wrote {result.path}")
        for name, path in result.extra_files.items():
            print(f"  wrote {path}")
        if "theorem_2_3_3.csv" in result.extra_files:
            header, rows = theorem_233_table(theorem_233_curves(result.dataset))
            print("Theorem 2.3.3: mean over seeds of the worst-channel max |y - y_des| "
                  "after the transient")
            print(format_table(header, rows))
    return 0


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    out = pathlib.Path(args.out or "report")
    report = reproduce(out, quick=args.quick, only=args.only, progress=not args.quiet)
    failed = [c for c in report.checks if not c.passed]
    if not args.quiet:
        print(f"reproduced {len(report.scenarios)} scenarios: {len(report.checks)} checks, "
              f"{len(failed)} failed; report: {out / 'index.html'}")
        for c in failed:
            print(f"  FAILED {c.scenario}: {c.description} (measured {c.measured})")
    if failed:
        print(f"l1coord: error: {len(failed)} of {len(report.checks)} expected properties "
              f"failed; see {out / 'index.html'}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="l1coord", description="L1 adaptive control and multi-agent "
                     "coordination: run the dissertation's scenarios.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p_list = sub.add_parser("list", help="list the registered scenarios")
    p_list.set_defaults(func=_cmd_list)
    p_run = sub.add_parser("run", help="run one scenario and write its outputs")
    p_run.add_argument("scenario", help="scenario id (see 'l1coord list')")
    p_run.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a parameter (repeatable)")
    p_run.add_argument("--config", metavar="FILE.toml", help="parameter values from a TOML file")
    p_run.add_argument("--out", metavar="DIR", help="output directory (default runs/ID)")
    p_run.add_argument("--seed", type=int, default=None,
                       help="draw the uncertain parameters from this seed (default: nominal)")
    p_run.add_argument("--no-figures", action="store_true", help="skip the figures")
    p_run.add_argument("--quiet", action="store_true", help="print nothing on success")
    p_run.set_defaults(func=_cmd_run)
    p_rep = sub.add_parser("reproduce", help="rerun every dissertation scenario and write a "
                           "browsable report (DIR/index.html)")
    p_rep.add_argument("--quick", action="store_true",
                       help="shorter horizons and fewer agents (a few minutes in all)")
    p_rep.add_argument("--out", metavar="DIR", help="output directory (default report)")
    p_rep.add_argument("--only", metavar="PATTERN",
                       help="scenario ids matching a glob (ch6-*) or containing a substring")
    p_rep.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p_rep.set_defaults(func=_cmd_reproduce)
    p_sw = sub.add_parser("sweep", help="parameter sweep and Monte Carlo study of a scenario")
    p_sw.add_argument("scenario", nargs="?", help="scenario id (or 'scenario' in --config)")
    p_sw.add_argument("--grid", action="append", metavar="KEY=V1,V2,...",
                      help="grid axis (repeatable); tuple parameters separate values by ';'")
    p_sw.add_argument("--seeds", type=int, default=None,
                      help="Monte Carlo seeds per grid point (0: the nominal plant once)")
    p_sw.add_argument("--base-seed", type=int, default=None,
                      help="base of the SeedSequence streams (default 0)")
    p_sw.add_argument("--nominal", action="store_true",
                      help="run the nominal plant (seed None) once per grid point")
    p_sw.add_argument("--set", action="append", metavar="KEY=VALUE",
                      help="fixed override at every point (repeatable)")
    p_sw.add_argument("--config", metavar="FILE.toml",
                      help="sweep from a TOML file: scenario, seeds, [grid], [params]")
    p_sw.add_argument("--out", metavar="DIR", help="output directory (default runs/sweep-ID)")
    p_sw.add_argument("--format", choices=("netcdf", "zarr"), default="netcdf",
                      help="result format (zarr needs 'pip install zarr')")
    p_sw.add_argument("--executor", choices=("local", "cluster", "serial"), default=None,
                      help="local Dask cluster (default), an existing cluster, or serial")
    p_sw.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                      help="run on this Dask scheduler (default $DASK_SCHEDULER_ADDRESS)")
    p_sw.add_argument("--workers", type=int, default=None,
                      help="worker processes of the local cluster (default: one per core)")
    p_sw.add_argument("--batch-size", type=int, default=None,
                      help="runs per task (default: automatic; 1: one task per run)")
    p_sw.add_argument("--no-figures", action="store_true", help="skip the figures")
    p_sw.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p_sw.set_defaults(func=_cmd_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UnknownNameError as exc:
        print(f"l1coord: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except L1CoordError as exc:
        print(f"l1coord: error: {exc}", file=sys.stderr)
        return EXIT_FAILED if not isinstance(exc, ValueError | TypeError) else EXIT_USAGE
    except KeyboardInterrupt:
        print("l1coord: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
