"""``l1coord reproduce``: rerun every registered scenario and write one browsable report.

Runs each scenario (its ``quick`` variant with ``quick=True``), writes its outputs
under ``DIR/<scenario>/``, evaluates its expected properties (the spec's
``checks``), and writes ``DIR/index.html``: one self-contained page (figures
and animations embedded as data URIs, no network access needed) with a summary
table of every check, then per scenario what it reproduces, its parameters
(our own choices marked), its metrics per tracker and its figures, the
interpretation notes of the printed text (the feed-forward gain and the sign
of Assumption 2.2.1 of chapter 2, and that no printed setting of section 2.4
reproduces the axis of figure 2.4.3), library versions and the run date.

A scenario that raises is recorded as a failed check ("runs"), never hidden;
the report's ``passed`` is False when any check fails, and the command then
exits non-zero.

Quick runs are kept in a cache shared with the documentation build
(``$L1COORD_RUN_CACHE``, default ``~/.cache/l1coord/runs``): a quick run is
reused while the scenario's quick parameters, the code of :mod:`l1coord` and the
versions of the libraries it uses are unchanged, and copied into
``DIR/<scenario>/``; the report marks reused runs.  ``cache=False``
(``l1coord reproduce --quick --no-cache``) runs every scenario again; removing
the directory clears the cache.
"""

from __future__ import annotations

import base64
import datetime as _dt
import fnmatch
import html
import os
import pathlib
import shutil
import time
import traceback
from dataclasses import dataclass, field

from . import _runcache, scenarios
from ._outdir import staged_write
from ._validate import progress_callback
from .errors import OutputError, ParameterTypeError, UnknownNameError, describe
from .scenarios.outputs import check_output_dir, locked_output_dir
from .sim.result import atomic_write, versions

__all__ = ["Check", "ScenarioReport", "ReproduceReport", "reproduce", "select_ids", "render_html"]

TRACKERS = ("ideal", "l1", "nominal", "mrac")


@dataclass(frozen=True)
class Check:
    """One expected property of one scenario and its measured value."""

    scenario: str
    description: str
    measured: str
    passed: bool


@dataclass(frozen=True)
class ScenarioReport:
    """What one scenario produced."""

    scenario: str
    spec: dict
    status: str
    message: str
    metrics: dict
    checks: tuple
    files: tuple
    seconds: float
    error: str = ""
    cached: bool = False


@dataclass(frozen=True)
class ReproduceReport:
    """All scenarios of a reproduce run."""

    scenarios: tuple
    out_dir: pathlib.Path
    quick: bool
    started: str
    versions: dict = field(default_factory=dict)

    @property
    def checks(self) -> list[Check]:
        return [c for s in self.scenarios for c in s.checks]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def select_ids(only: str | None) -> list[str]:
    """Registered ids matching ``only`` (a glob such as ``"ch6-*"`` or a substring)."""
    ids = scenarios.ids()
    if not only:
        return ids
    pattern = only if any(ch in only for ch in "*?[") else f"*{only}*"
    chosen = [i for i in ids if fnmatch.fnmatchcase(i, pattern)]
    if not chosen:
        raise UnknownNameError(
            f"argument --only: no scenario matches {only!r}; known: {', '.join(ids)}"
        )
    return chosen


def _run_one(sid: str, out_dir: pathlib.Path, quick: bool, cache=None) -> ScenarioReport:
    """Run ``sid`` (its quick variant if ``quick``) and write its outputs under ``out_dir/sid``.

    With ``quick`` and a ``cache`` root (a path, or True for the default), the
    run comes from the shared run cache (see :mod:`l1coord._runcache`).
    """
    if quick and cache is not None and cache is not False and _runcache.cacheable(sid):
        root = None if cache is True else pathlib.Path(cache)
        with _quick_entry(sid, root) as (doc, run_dir, cached):
            return _copy_run(doc, run_dir, out_dir / sid, cached)
    spec = scenarios.get(sid)
    if quick:
        spec = spec.quick_spec()
    return _execute(sid, spec, out_dir / sid)


def _execute(sid: str, spec, dest: pathlib.Path, outcome=None) -> ScenarioReport:
    """Run ``spec`` (seed None) and write its outputs into ``dest``; ``outcome``: its run,
    already made (``scenarios.run(spec, None)``), to write instead of running again."""
    t0 = time.perf_counter()
    try:
        if outcome is None:
            outcome = scenarios.run(spec, None)
        paths = scenarios.write_outputs(outcome, dest)
        raw = spec.checks(outcome) if spec.checks is not None else []
        checks = tuple(Check(sid, str(d), str(m), bool(ok)) for d, m, ok in raw)
        if outcome.status != "success":
            checks = (
                Check(sid, "run completes", f"{outcome.status}: {outcome.message}", False),
            ) + checks
        return ScenarioReport(
            scenario=sid,
            spec=spec.describe(),
            status=outcome.status,
            message=outcome.message,
            metrics=outcome.metrics,
            checks=checks,
            files=tuple(sorted(str(p) for p in paths.values())),
            seconds=time.perf_counter() - t0,
        )
    except Exception as exc:  # recorded, shown on the page, and failing the exit status
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        return ScenarioReport(
            scenario=sid,
            spec=spec.describe(),
            status="failed",
            message=detail,
            metrics={},
            checks=(Check(sid, "runs without error", detail, False),),
            files=(),
            seconds=time.perf_counter() - t0,
            error=detail,
        )


def _quick_entry(sid: str, root=None, outcome=None):
    """The cached quick run of ``sid`` (run now if missing, or written from ``outcome``,
    the quick variant's run with seed None made already), see ``_runcache.quick_entry``.

    Yields ``(summary, run_dir, cached)`` with the entry's lock held: the
    summary holds the fields of :class:`ScenarioReport` (``files`` relative to
    ``run_dir``, ``checks`` as ``[description, measured, passed]``); ``run_dir``
    is None for a run that raised (never stored).
    """
    from .scenarios.outputs import to_jsonable

    def produce(run_dir: pathlib.Path) -> tuple[dict, bool]:
        rep = _execute(sid, scenarios.get(sid).quick_spec(), run_dir, outcome)
        doc = {
            "status": rep.status,
            "message": rep.message,
            "error": rep.error,
            "metrics": to_jsonable(rep.metrics),
            "spec": to_jsonable(rep.spec),
            "seconds": rep.seconds,
            "ran": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "checks": [[c.description, c.measured, c.passed] for c in rep.checks],
            "files": sorted(str(pathlib.Path(f).relative_to(run_dir)) for f in rep.files),
        }
        return doc, not rep.error

    return _runcache.quick_entry(sid, produce, root)


def _copy_run(doc: dict, run_dir, dest: pathlib.Path, cached: bool) -> ScenarioReport:
    """The report of a cached run, its outputs copied into ``dest`` (staged)."""
    sid = doc["scenario"]
    files: tuple = ()
    if run_dir is not None:
        names = {p.name for p in run_dir.iterdir()}

        def write(stage: pathlib.Path) -> None:
            for name in sorted(names):
                src = run_dir / name
                if src.is_dir():
                    shutil.copytree(src, stage / name)
                else:
                    shutil.copy2(src, stage / name)

        staged_write(dest, write, owned=names | {"result.nc", "metrics.json", "figures"})
        files = tuple(sorted(str(dest / rel) for rel in doc["files"]))
    return ScenarioReport(
        scenario=sid,
        spec=doc["spec"],
        status=doc["status"],
        message=doc["message"],
        metrics=doc["metrics"],
        checks=tuple(Check(sid, d, m, bool(ok)) for d, m, ok in doc["checks"]),
        files=files,
        seconds=float(doc["seconds"]),
        error=doc["error"],
        cached=cached,
    )


def reproduce(
    out_dir,
    *,
    quick: bool = False,
    only: str | None = None,
    progress=None,
    cache: bool | str | os.PathLike = True,
) -> ReproduceReport:
    """Run the selected scenarios, write their outputs and ``index.html`` under ``out_dir``.

    The report holds the directory's lock while it runs (a second report into
    the same directory is refused); the previous ``index.html`` is removed
    before the first scenario runs and the new one is written last, so an
    ``index.html`` always describes the scenario directories beside it.

    Parameters
    ----------
    out_dir : path
    quick : bool
        Run each scenario's ``quick`` variant.
    only : str, optional
        A glob (``"ch6-*"``) or substring selecting scenario ids.
    progress : callable, optional
        Called as ``progress(done, total)`` after each scenario.  ``None``
        (default): silent.
    cache : bool or path
        With ``quick``: reuse and store the quick runs in the run cache
        (``True``: ``$L1COORD_RUN_CACHE`` or ``~/.cache/l1coord/runs``; a path:
        that directory; ``False``: run every scenario again, store nothing).
    """
    progress = progress_callback("progress", progress)
    if not isinstance(cache, (bool, str, os.PathLike)):
        raise ParameterTypeError(describe("cache", "a bool or a directory path", cache))
    ids = select_ids(only)
    with locked_output_dir(out_dir):
        out = check_output_dir(out_dir)
        try:
            (out / "index.html").unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise OutputError(
                f"cannot replace {str(out / 'index.html')!r}: {exc.strerror or exc}"
            ) from None
        return _reproduce(out, ids, quick, progress, cache)


def _reproduce(out: pathlib.Path, ids: list[str], quick: bool, progress, cache) -> ReproduceReport:
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    reports = []
    for i, sid in enumerate(ids):
        reports.append(_run_one(sid, out, quick, cache))
        if progress is not None:
            progress(i + 1, len(ids))
    report = ReproduceReport(
        scenarios=tuple(reports), out_dir=out, quick=quick, started=started, versions=versions()
    )
    page = render_html(report)
    atomic_write(out / "index.html", lambda tmp: pathlib.Path(tmp).write_text(page))
    return report


# ---------------------------------------------------------------------------- HTML
_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
td.pass { color: #176b2c; font-weight: bold; } td.fail { color: #b00020; font-weight: bold; }
tr.fail td { background: #fde8ec; }
.note { background: #f7f7e8; border-left: 4px solid #c9b458; padding: 0.5em 1em; }
figure { display: inline-block; margin: 0.5em; } img { max-width: 520px; border: 1px solid #ddd; }
.choice { color: #8a5a00; font-size: 0.85em; } code { background: #f4f4f4; }
"""


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        if len(value) > 8:
            return f"[{', '.join(_fmt(v) for v in value[:8])}, ...] ({len(value)} values)"
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _flatten(metrics: dict, prefix: str = "") -> dict:
    flat = {}
    for key, val in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(val, dict):
            flat.update(_flatten(val, f"{name}."))
        else:
            flat[name] = val
    return flat


def _metrics_table(metrics: dict) -> str:
    if not metrics:
        return "<p>No metrics (the run failed).</p>"
    per_tracker = {k: v for k, v in metrics.items() if k in TRACKERS and isinstance(v, dict)}
    rows = []
    if per_tracker:
        cols = [t for t in TRACKERS if t in per_tracker]
        flat = {t: _flatten(per_tracker[t]) for t in cols}
        names = sorted({n for f in flat.values() for n in f})
        rows.append(
            "<tr><th>metric</th>" + "".join(f"<th>{html.escape(c)}</th>" for c in cols) + "</tr>"
        )
        for n in names:
            rows.append(
                f"<tr><td>{html.escape(n)}</td>"
                + "".join(f"<td>{html.escape(_fmt(flat[c].get(n, '')))}</td>" for c in cols)
                + "</tr>"
            )
        rest = {k: v for k, v in metrics.items() if k not in per_tracker}
    else:
        rest = metrics
    other = _flatten(rest)
    if other:
        rows.append("<tr><th>metric</th><th colspan='4'>value</th></tr>")
        for n, v in other.items():
            rows.append(
                f"<tr><td>{html.escape(n)}</td><td colspan='4'>{html.escape(_fmt(v))}</td></tr>"
            )
    return "<table>" + "".join(rows) + "</table>"


def _data_uri(path: pathlib.Path) -> str:
    mime = {
        ".png": "image/png",
        ".gif": "image/gif",
        ".jpg": "image/jpeg",
        ".svg": "image/svg+xml",
    }[path.suffix.lower()]
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _figures(rep: ScenarioReport) -> str:
    imgs = []
    for f in rep.files:
        p = pathlib.Path(f)
        if p.suffix.lower() in (".png", ".gif") and p.is_file():
            imgs.append(
                f"<figure><img alt='{html.escape(p.name)}' src='{_data_uri(p)}'>"
                f"<figcaption>{html.escape(p.name)}</figcaption></figure>"
            )
    return "".join(imgs) or "<p>No figures.</p>"


def _params(spec: dict) -> str:
    ours = set(spec.get("our_choice", ()))
    rows = ["<tr><th>parameter</th><th>value</th></tr>"]
    for k, v in spec.get("parameters", {}).items():
        mark = " <span class='choice'>(our choice)</span>" if k in ours else ""
        rows.append(
            f"<tr><td><code>{html.escape(k)}</code>{mark}</td><td>{html.escape(_fmt(v))}</td></tr>"
        )
    return "<table>" + "".join(rows) + "</table>"


def render_html(report: ReproduceReport) -> str:
    """The self-contained report page."""
    from .scenarios.ch2 import FIG_243_NOTE, K_G_NOTE, SIGN_NOTE

    checks = report.checks
    n_fail = sum(not c.passed for c in checks)
    head = (
        f"<h1>l1coord: reproduction of <i>Adaptive Control for Distributed Multi-Agent "
        f"Coordination</i></h1><p>{len(report.scenarios)} scenarios, {len(checks)} checks, "
        f"<b>{'all passed' if n_fail == 0 else f'{n_fail} failed'}</b>"
        f"{' (quick variants)' if report.quick else ''}. Run {html.escape(report.started)}."
        "</p>"
    )
    rows = ["<tr><th>scenario</th><th>expected property</th><th>measured</th><th></th></tr>"]
    for c in checks:
        cls = "pass" if c.passed else "fail"
        rows.append(
            f"<tr class='check {cls}'><td><a href='#{html.escape(c.scenario)}'>"
            f"{html.escape(c.scenario)}</a></td><td>{html.escape(c.description)}</td>"
            f"<td>{html.escape(c.measured)}</td><td class='{cls}'>"
            f"{'&#10004;' if c.passed else '&#10008;'}</td></tr>"
        )
    summary = "<h2>Summary</h2><table id='summary'>" + "".join(rows) + "</table>"
    notes = (
        "<h2>Reading the printed text</h2>"
        f"<p class='note'>{html.escape(K_G_NOTE)}</p>"
        f"<p class='note'>{html.escape(SIGN_NOTE)}</p>"
        f"<p class='note'>{html.escape(FIG_243_NOTE)}</p>"
    )
    sections = []
    for rep in report.scenarios:
        spec = rep.spec
        cite = (
            f"Chapter {html.escape(spec.get('chapter', ''))}; figures "
            f"{html.escape(', '.join(spec.get('figures', [])) or '-')}; equations "
            f"{html.escape(', '.join(spec.get('equations', [])) or '-')}."
        )
        status = html.escape(rep.status) + (f": {html.escape(rep.message)}" if rep.message else "")
        spec_notes = "".join(f"<p class='note'>{html.escape(n)}</p>" for n in spec.get("notes", []))
        sections.append(
            f"<section id='{html.escape(rep.scenario)}'><h2>{html.escape(rep.scenario)}: "
            f"{html.escape(spec.get('title', ''))}</h2><p>{cite}</p>"
            f"<p>Reproduces: {html.escape(spec.get('reproduces', ''))}</p>"
            f"<p>Status: {status} ({rep.seconds:.1f} s"
            f"{', reused from the run cache' if rep.cached else ''})</p>{spec_notes}"
            f"<h3>Parameters</h3>{_params(spec)}<h3>Metrics</h3>{_metrics_table(rep.metrics)}"
            f"<h3>Figures</h3>{_figures(rep)}</section>"
        )
    vers = ", ".join(f"{k} {v}" for k, v in report.versions.items())
    foot = (
        f"<hr><p>Library versions: {html.escape(vers)}. "
        f"Run date: {html.escape(report.started)}.</p>"
    )
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<title>l1coord reproduction report</title>"
        f"<style>{_CSS}</style></head><body>{head}{summary}{notes}{''.join(sections)}"
        f"{foot}</body></html>\n"
    )
