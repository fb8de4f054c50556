"""Sphinx extension of the l1coord documentation: generated API and scenario pages.

At ``builder-inited`` it writes, into the source directory (both folders are
generated, never edited by hand):

* ``api/``: one page per public module of :mod:`l1coord` (every module whose
  dotted name has no part starting with an underscore).  Each page documents
  every name of the module's ``__all__``.  An object exported by several modules
  is documented once, in the module that defines it (else the shallowest that
  exports it); the other modules give the name a short entry linking there.
* ``scenarios/``: one page per registered scenario (:func:`l1coord.scenarios.ids`).
  Each scenario's ``quick`` variant comes from the run cache that
  ``l1coord reproduce --quick`` also uses (``L1COORD_RUN_CACHE``, default
  ``~/.cache/l1coord/runs``; see ``l1coord._runcache``), and its page shows
  the citation, the parameters (our own choices marked), the expected properties
  with their measured values, the metrics and the figures of that run.  A run is
  reused while the code of :mod:`l1coord` (its sources without docstrings and
  comments), the versions of the libraries it uses and the quick spec are
  unchanged; missing runs go to one worker process per core
  (``L1COORD_DOCS_JOBS`` to change).

A run that fails, or an expected property that does not hold, is reported as a
Sphinx warning, so a build with ``-W`` fails on it.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import os
import pathlib
import pkgutil
import re
import shutil
import time

from sphinx.util import logging

logger = logging.getLogger(__name__)

TRACKERS = ("ideal", "l1", "nominal", "mrac")
SHORT = 8  # vectors longer than this are series: left in the run's files, not shown


# ----------------------------------------------------------------------------- helpers
def esc(text) -> str:
    """``text`` as literal reST inline text (every markup character escaped)."""
    out = []
    for ch in str(text):
        out.append("\\" + ch if ch in "\\*`|_[]<>:" else ch)
    return " ".join("".join(out).split())


def literal(value) -> str:
    """``value`` as an inline literal (``repr`` of strings is avoided)."""
    text = " ".join(str(value).split())
    return f"``{text}``" if text and "``" not in text else esc(text)


def fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(fmt(v) for v in value) + "]"
    return str(value)


def short(value) -> bool:
    if isinstance(value, (list, tuple)):
        return len(value) <= SHORT and all(
            short(v) and not isinstance(v, (list, tuple, dict)) for v in value
        )
    return isinstance(value, (int, float, str, bool)) or value is None


def flatten(metrics: dict, prefix: str = "") -> dict:
    flat = {}
    for key, val in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(val, dict):
            flat.update(flatten(val, f"{name}."))
        else:
            flat[name] = val
    return flat


def list_table(header: list[str], rows: list[list[str]], widths: str | None = None) -> str:
    lines = [".. list-table::", "   :header-rows: 1"]
    if widths:
        lines.append(f"   :widths: {widths}")
    lines.append("")
    for row in [header] + rows:
        lines.append("   * - " + (row[0] or " "))
        lines.extend("     - " + (cell or " ") for cell in row[1:])
    return "\n".join(lines) + "\n"


def write_if_changed(path: pathlib.Path, text: str) -> None:
    """Write ``text`` only when it differs, so Sphinx rereads only what changed."""
    if path.is_file() and path.read_text() == text:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def heading(text: str, char: str = "=") -> str:
    return f"{text}\n{char * len(text)}\n"


# --------------------------------------------------------------------------------- API
@functools.lru_cache(maxsize=1)
def public_modules() -> tuple[str, ...]:
    """``l1coord`` and every public module under it, packages before their modules."""
    import l1coord

    names = ["l1coord"]
    for info in pkgutil.walk_packages(l1coord.__path__, "l1coord."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return tuple(sorted(names, key=lambda n: (n.count("."), n)))


def _kind(obj) -> str:
    """``"module"``, ``"class"``, ``"function"`` or ``"data"`` (compiled: ``"function"``)."""
    if inspect.ismodule(obj):
        return "module"
    if inspect.isclass(obj):
        return "class"
    if inspect.isroutine(obj) or (callable(obj) and hasattr(obj, "py_func")):
        return "function"
    return "data"


def api_entries() -> dict[str, list[tuple[str, str, str]]]:
    """Per public module: ``(name, canonical dotted name, kind)`` of its ``__all__``.

    The canonical name of an object is where it is defined, when that module is
    public and exports it (so the short references of its docstring resolve in
    its own module), else the first (shallowest) public module that exports it.
    Numbers and strings have no identity to follow: each exporting module
    documents its own.
    """
    modules = public_modules()
    exports = {m: tuple(getattr(importlib.import_module(m), "__all__", ())) for m in modules}
    home: dict[int, str] = {}
    for modname in modules:
        mod = importlib.import_module(modname)
        for name in exports[modname]:
            obj = getattr(mod, name)
            defined = getattr(obj, "__module__", None)
            if (
                _kind(obj) != "data"
                and defined in exports
                and name in exports[defined]
                and getattr(importlib.import_module(defined), name, None) is obj
            ):
                home.setdefault(id(obj), f"{defined}.{name}")
            home.setdefault(id(obj), f"{modname}.{name}")
    entries: dict[str, list[tuple[str, str, str]]] = {}
    for modname in modules:
        mod = importlib.import_module(modname)
        rows = []
        for name in exports[modname]:
            obj = getattr(mod, name)
            kind = _kind(obj)
            if kind == "module":
                canonical = obj.__name__
            elif kind == "data" and isinstance(obj, (int, float, str, bool, bytes)):
                canonical = f"{modname}.{name}"
            else:
                canonical = home[id(obj)]
            rows.append((name, canonical, kind))
        entries[modname] = rows
    return entries


def _attr_docs(modname: str) -> dict[str, list[str]]:
    """``#:`` comments and string literals documenting the module's variables."""
    from sphinx.pycode import ModuleAnalyzer

    try:
        found = ModuleAnalyzer.for_module(modname).find_attr_docs()
    except Exception:  # no source available: nothing documented
        return {}
    return {name: list(lines) for (scope, name), lines in found.items() if scope == ""}


ROLE = re.compile(r":(?:py:)?[a-z]+:`~?([^`<]*?)(?:\s*<[^`]*>)?`")


def _first_paragraph(lines) -> str:
    """The first paragraph, cross-references made literals (for a table on another page)."""
    text = "\n".join(lines).strip().split("\n\n")[0]
    text = ROLE.sub(lambda m: f"``{m.group(1).strip()}``", " ".join(text.split()))
    return text.rstrip(":") if text.endswith("::") else text


def _data_summary(obj, doc: list[str] | None) -> str:
    from l1coord.scenarios import ScenarioSpec

    if isinstance(obj, ScenarioSpec):
        return f"The scenario :doc:`{obj.id} </scenarios/{obj.id}>`: {esc(obj.title)}."
    if doc:
        return _first_paragraph(doc)
    text = repr(obj)
    value = f" {literal(text)}" if len(text) <= 60 else ""
    return f"{esc(type(obj).__name__)}{value}"


def _data_entry(dotted: str, obj, doc: list[str] | None) -> str:
    from l1coord.scenarios import ScenarioSpec

    modname, name = dotted.rsplit(".", 1)
    lines = [f".. py:data:: {name}", f"   :module: {modname}"]
    text = repr(obj)
    if len(text) <= 60 and "\n" not in text:
        lines.append(f"   :value: {text}")
    lines.append("")
    if isinstance(obj, ScenarioSpec):
        lines.append(
            f"   A :py:class:`~l1coord.scenarios.ScenarioSpec`: the registered scenario "
            f":doc:`{obj.id} </scenarios/{obj.id}>` ({esc(obj.title)})."
        )
    elif doc:
        lines.extend(f"   {line}" for line in doc)
    else:
        lines.append(f"   A ``{type(obj).__name__}``.")
    return "\n".join(lines) + "\n"


def module_page(modname: str, rows) -> str:
    mod = importlib.import_module(modname)
    attr_docs = _attr_docs(modname)
    parts = [heading(f"``{modname}``"), f".. automodule:: {modname}\n   :no-members:\n"]
    subs = [m for m in public_modules() if m.rsplit(".", 1)[0] == modname and m != modname]
    if subs:
        parts.append("Modules: " + ", ".join(f":py:mod:`{m}`" for m in subs) + ".\n")
    if not rows:
        parts.append("This module exports no names.\n")
        return "\n".join(parts)
    table = []
    for name, canonical, kind in rows:
        obj = getattr(mod, name)
        if kind == "module":
            table.append(
                [
                    f":py:mod:`{name} <{canonical}>`",
                    _first_paragraph((obj.__doc__ or "").split("\n")),
                ]
            )
            continue
        if kind == "data":
            summary = _data_summary(obj, attr_docs.get(name))
        else:
            summary = _first_paragraph((inspect.getdoc(obj) or "").split("\n"))
        table.append([f":py:obj:`{name} <{canonical}>`", summary])
    parts.append(heading("Exported names", "-"))
    parts.append(f"``{modname}.__all__`` ({len(rows)} names):\n")
    parts.append(list_table(["name", "summary"], table, "30 70"))
    parts.append(heading("Reference", "-"))
    modules = set(public_modules())
    directive = {"class": "py:class", "function": "py:function", "data": "py:data"}
    for name, canonical, kind in rows:
        obj = getattr(mod, name)
        dotted = f"{modname}.{name}"
        if kind == "module":
            continue
        if canonical != dotted:
            if dotted in modules:  # the name of a submodule, shadowed by this attribute
                continue
            parts.append(
                f".. {directive[kind]}:: {name}\n   :module: {modname}\n"
                f"   :no-index-entry:\n\n"
                f"   Exported here; documented as :py:obj:`{canonical}`.\n"
            )
        elif kind == "class":
            parts.append(f".. autoclass:: {dotted}\n   :members:\n")
        elif kind == "function":
            parts.append(f".. autofunction:: {dotted}\n")
        else:
            parts.append(_data_entry(dotted, obj, attr_docs.get(name)))
    return "\n".join(parts)


def write_api(srcdir: pathlib.Path) -> list[str]:
    entries = api_entries()
    out = srcdir / "api"
    out.mkdir(exist_ok=True)
    keep = {"index.rst"}
    for modname, rows in entries.items():
        write_if_changed(out / f"{modname}.rst", module_page(modname, rows))
        keep.add(f"{modname}.rst")
    toc = "\n".join(f"   {m}" for m in entries)
    index = (
        heading("API reference")
        + "\nGenerated from the docstrings: every public module of ``l1coord`` and every "
        "name of its ``__all__``.  An object exported by several modules (a package "
        "re-exporting its modules' names) is documented in full in the module that "
        "defines it; the other modules list it and link there.\n\n"
        + f".. toctree::\n   :maxdepth: 1\n\n{toc}\n"
    )
    write_if_changed(out / "index.rst", index)
    for stale in out.glob("*.rst"):
        if stale.name not in keep:
            stale.unlink()
    return list(entries)


# --------------------------------------------------------------------------- scenarios
CHAPTER_PAGES = (
    ("2", "chapter2"),
    ("3", "chapter3"),
    ("toolbox", "l1_toolbox"),
    ("4", "framework"),
    ("5", "framework"),
    ("6", "framework"),
    ("7", "framework"),
    ("8", "framework"),
)


def chapter_page(sid: str, chapter: str) -> str | None:
    if sid.endswith("-ideal") or sid == "flocking-obstacles":
        return "coordination"
    if sid.startswith("l1-"):
        return "l1_toolbox"
    head = str(chapter).strip().split(".")[0].split()[0] if str(chapter).strip() else ""
    for key, page in CHAPTER_PAGES:
        if head == key:
            return page
    return None


def stored_runs(ids, root: pathlib.Path) -> set[str]:
    """The scenarios whose quick run is in the cache under ``root`` now."""
    from l1coord import _runcache

    return {
        sid for sid in ids if (root / sid / _runcache.run_key(sid) / _runcache.MARKER).is_file()
    }


def fresh_run(sid: str, root: pathlib.Path) -> dict:
    """Run the quick variant of ``sid`` into the cache (in a worker process)."""
    from l1coord import reproduce

    with reproduce._quick_entry(sid, root) as (doc, _run_dir, _cached):
        return doc


def run_all(ids, root: pathlib.Path) -> set[str]:
    """Run the quick variants missing from the cache; the ids run by this build.

    Missing runs go to ``L1COORD_DOCS_JOBS`` worker processes (default: one per core),
    each run in its own process state; ``L1COORD_DOCS_JOBS=1`` leaves them to
    :func:`scenario_docs`, which runs them here.
    """
    missing = [sid for sid in ids if sid not in stored_runs(ids, root)]
    jobs = int(os.environ.get("L1COORD_DOCS_JOBS", os.cpu_count() or 1))
    if len(missing) > 1 and jobs > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(
            max_workers=min(jobs, len(missing)), mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            list(pool.map(fresh_run, missing, [root] * len(missing)))
    return set(missing)


def metrics_section(metrics: dict) -> str:
    if not metrics:
        return "No metrics (the run failed).\n"
    per = {k: v for k, v in metrics.items() if k in TRACKERS and isinstance(v, dict)}
    parts = []
    if per:
        cols = [t for t in TRACKERS if t in per]
        flat = {t: flatten(per[t]) for t in cols}
        names = sorted({n for f in flat.values() for n in f})
        rows = [
            [literal(n)]
            + [esc(fmt(flat[c][n])) if n in flat[c] and short(flat[c][n]) else "" for c in cols]
            for n in names
            if any(short(flat[c].get(n)) for c in cols if n in flat[c])
        ]
        if rows:
            parts.append(list_table(["metric"] + cols, rows))
    rest = flatten({k: v for k, v in metrics.items() if k not in per})
    rows = [[literal(n), esc(fmt(v))] for n, v in sorted(rest.items()) if short(v)]
    if rows:
        parts.append(list_table(["metric", "value"], rows, "40 60"))
    return "\n".join(parts) or "The run's metrics are all series (see ``metrics.json``).\n"


def scenario_page(sid: str, doc: dict, figdir: pathlib.Path, run_dir) -> str:
    from l1coord import scenarios

    full = scenarios.get(sid)
    quick = full.quick_spec()
    parts = [f".. _scenario-{sid}:\n", heading(f"``{sid}``: {esc(full.title)}")]
    cite = [f"**Chapter** {esc(full.chapter)}"]
    if full.figures:
        cite.append("**figures** " + esc(", ".join(full.figures)))
    if full.equations:
        cite.append("**equations** " + esc(", ".join(full.equations)))
    parts.append("; ".join(cite) + ".\n")
    parts.append(esc(full.reproduces) + "\n")
    page = chapter_page(sid, full.chapter)
    if page:
        parts.append(f"The model, the controller and our choices: :doc:`../{page}`.\n")
    parts.append(
        f"Run it: ``l1coord run {sid} --out DIR`` (full horizon); this page shows "
        "its quick variant, run with the code the documentation was built from.\n"
    )
    for note in full.notes:
        parts.append(".. note::\n\n   " + esc(note) + "\n")

    parts.append(heading("Parameters", "-"))
    rows = []
    for name, prm in full.params.items():
        value = full.values[name]
        qv = quick.values[name]
        rows.append(
            [
                literal(name),
                literal(fmt(value)),
                literal(fmt(qv)) if name in full.quick else "",
                "ours" if prm.our_choice else "",
                esc(prm.doc),
            ]
        )
    parts.append(
        list_table(["parameter", "default", "quick", "choice", "meaning"], rows, "18 14 12 8 48")
    )
    if full.uncertain:
        rows = [
            [literal(u.name), esc(u.distribution), esc(fmt(u.low)), esc(fmt(u.high)), esc(u.doc)]
            for u in full.uncertain
        ]
        parts.append("Drawn by an integer seed (Monte Carlo):\n")
        parts.append(
            list_table(["parameter", "distribution", "low / mean", "high / std", "meaning"], rows)
        )

    parts.append(heading("Quick run", "-"))
    state = "reused from the cache" if doc["cached"] else "run for this build"
    ran = f", {doc['ran']}" if doc.get("ran") else ""
    parts.append(f"Status ``{doc['status']}`` ({state}; {doc['seconds']:.1f} s when run{ran}).\n")
    if doc["message"]:
        parts.append(esc(doc["message"]) + "\n")
    if doc["checks"]:
        rows = [[esc(d), esc(m), "pass" if ok else "**FAIL**"] for d, m, ok in doc["checks"]]
        parts.append(heading("Expected properties", "~"))
        parts.append(list_table(["property", "measured", "result"], rows, "50 35 15"))
    parts.append(heading("Metrics", "~"))
    parts.append(metrics_section(doc["metrics"]))

    images = [f for f in doc["files"] if f.endswith((".png", ".gif", ".svg"))]
    if run_dir is None:
        images = []
    if images:
        parts.append(heading("Figures", "~"))
    dest = figdir / sid
    dest.mkdir(parents=True, exist_ok=True)
    for rel in images:
        src = run_dir / rel
        target = dest / pathlib.Path(rel).name
        if not target.is_file() or target.read_bytes() != src.read_bytes():
            shutil.copyfile(src, target)
        caption = pathlib.Path(rel).stem.replace("_", " ")
        parts.append(
            f".. figure:: figures/{sid}/{target.name}\n   :width: 90%\n"
            f"   :alt: {esc(caption)}\n\n   {esc(caption)}\n"
        )
    return "\n".join(parts)


def write_scenarios(srcdir: pathlib.Path, root: pathlib.Path) -> list[str]:
    from l1coord import reproduce, scenarios

    out = srcdir / "scenarios"
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ran = run_all(scenarios.ids(), root)
    total = 0.0
    rows = []
    for sid in scenarios.ids():
        # the entry's lock is held while the page copies the run's figures
        with reproduce._quick_entry(sid, root) as (doc, run_dir, _cached):
            doc = {**doc, "cached": sid not in ran}
            if not doc["cached"]:
                total += doc["seconds"]
                logger.info(f"l1coord: ran {sid} (quick) in {doc['seconds']:.1f} s")
            if doc["status"] != "success":
                logger.warning(
                    f"scenario {sid}: the quick run ended {doc['status']}: {doc['message']}"
                )
            for desc, measured, ok in doc["checks"]:
                if not ok:
                    logger.warning(f"scenario {sid}: expected property fails: {desc} ({measured})")
            write_if_changed(out / f"{sid}.rst", scenario_page(sid, doc, figdir, run_dir))
        spec = scenarios.get(sid)
        rows.append([f":doc:`{sid}`", esc(spec.chapter), esc(spec.title)])
    keep = {f"{sid}.rst" for sid in scenarios.ids()} | {"index.rst"}
    for stale in out.glob("*.rst"):
        if stale.name not in keep:
            stale.unlink()
    toc = "\n".join(f"   {sid}" for sid in scenarios.ids())
    index = (
        heading("Scenarios")
        + "\nEvery registered scenario (``l1coord list``), in the registry's order.  Each "
        "page shows the quick variant (``l1coord reproduce --quick``) run with the code "
        "this documentation was built from: its expected properties with the measured "
        "values, its metrics and its figures.\n\n"
        + list_table(["id", "chapter", "what it runs"], rows, "25 15 60")
        + f"\n.. toctree::\n   :hidden:\n\n{toc}\n"
    )
    write_if_changed(out / "index.rst", index)
    if total:
        elapsed = time.perf_counter() - t0
        logger.info(
            f"l1coord: scenario runs took {total:.1f} s of run time, {elapsed:.1f} s wall time"
        )
    return scenarios.ids()


def generate(app) -> None:
    from l1coord import _runcache

    srcdir = pathlib.Path(app.srcdir)
    root = _runcache.cache_root().resolve()
    write_api(srcdir)
    write_scenarios(srcdir, root)


def setup(app):
    app.connect("builder-inited", generate)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
