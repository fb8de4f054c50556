"""The cache of quick scenario runs shared by ``l1coord reproduce --quick`` and the docs build.

A quick run (the ``quick`` variant of a registered scenario) is stored under
``ROOT/<scenario>/<key>/``: its outputs in ``run/`` (as
:func:`l1coord.scenarios.write_outputs` writes them) and its summary in
``report.json``.  The key hashes the scenario id, its quick parameter values and
description, the code of :mod:`l1coord` (every module's syntax tree without
docstrings, so editing a docstring or a comment keeps the runs) and the versions
of Python and of the libraries that shape a run or its figures.  A changed
library or a changed scenario therefore never reuses a run; only the newest
entry of each scenario is kept.

``ROOT`` is ``$L1COORD_RUN_CACHE``, by default ``runs`` in the user cache directory
(``$XDG_CACHE_HOME/l1coord/runs``, else ``~/.cache/l1coord/runs``).  Removing the
directory clears the cache.

An entry is written through :func:`l1coord._outdir.staged_write` with
``report.json`` as its completion marker, so an interrupted run leaves no entry
that looks complete; an entry is read and written under its lock, so two
processes asking for the same run compute it once.  Runs that raise are not
stored (they are retried next time), nor are scenarios whose functions are
defined outside :mod:`l1coord` (their code is not part of the key).
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import importlib.metadata
import json
import os
import pathlib
import shutil
import sys
import time
from collections.abc import Callable, Iterator

from ._outdir import OutputBusyError, locked_output_dir, staged_write

__all__ = ["cache_root", "source_digest", "run_key", "cacheable", "quick_entry"]

ENV_VAR = "L1COORD_RUN_CACHE"
MARKER = "report.json"
#: distributions whose versions enter the key (the numerics, the files, the figures)
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "sympy", "xarray", "netCDF4", "matplotlib")


def cache_root() -> pathlib.Path:
    """``$L1COORD_RUN_CACHE``, else ``runs`` in the user cache directory."""
    env = os.environ.get(ENV_VAR)
    if env:
        return pathlib.Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "l1coord" / "runs"


def _code_only(source: str) -> str:
    """The module's syntax tree without docstrings (and, being a tree, without comments)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


def _versions() -> dict[str, str]:
    found = {"python": sys.version}
    for name in LIBRARIES:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "absent"
    return found


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """Hash of the code of :mod:`l1coord` and of the versions of the libraries it uses."""
    import l1coord

    digest = hashlib.sha256()
    root = pathlib.Path(l1coord.__file__).parent
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(_code_only(path.read_text()).encode())
    digest.update(json.dumps(_versions(), sort_keys=True).encode())
    return digest.hexdigest()


def run_key(sid: str) -> str:
    """The cache key of the quick run of the registered scenario ``sid``."""
    from . import scenarios

    spec = scenarios.get(sid).quick_spec()
    text = json.dumps(
        {"id": sid, "spec": spec.describe(), "code": source_digest()}, sort_keys=True, default=str
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _is_ours(func) -> bool:
    func = getattr(func, "py_func", func)
    module = getattr(func, "__module__", None) or ""
    return module == "l1coord" or module.startswith("l1coord.")


def cacheable(sid: str) -> bool:
    """Whether the run of ``sid`` is determined by the key (all its code is l1coord's)."""
    from . import scenarios

    spec = scenarios.get(sid)
    funcs = [spec.runner, spec.plotter, spec.checks, getattr(spec, "batch_runner", None)]
    return all(f is None or _is_ours(f) for f in funcs)


@contextlib.contextmanager
def _wait_for_lock(path: pathlib.Path, poll: float = 0.2) -> Iterator[None]:
    """Hold the lock of ``path``, waiting while another process holds it."""
    with contextlib.ExitStack() as stack:
        while True:
            try:
                stack.enter_context(locked_output_dir(path))
                break
            except OutputBusyError:
                time.sleep(poll)
        yield


class _NotStored(Exception):
    """Raised inside the staged write to discard a run that is not to be stored."""

    def __init__(self, doc: dict):
        super().__init__("run not stored")
        self.doc = doc


@contextlib.contextmanager
def quick_entry(
    sid: str,
    produce: Callable[[pathlib.Path], tuple[dict, bool]],
    root: str | os.PathLike | None = None,
) -> Iterator[tuple[dict, pathlib.Path | None, bool]]:
    """The stored quick run of ``sid``, produced now if the cache has none.

    ``produce(run_dir)`` runs the scenario, writes its outputs into ``run_dir``
    and returns ``(summary, store)``: a JSON-ready summary whose ``"files"`` are
    paths relative to ``run_dir``, and whether to store it.  The entry's lock
    is held while the caller reads it.

    Yields
    ------
    (dict, pathlib.Path or None, bool)
        The summary, the directory of the run's outputs (None for a run that
        was not stored) and whether it came from the cache.
    """
    root = pathlib.Path(os.path.abspath(root if root is not None else cache_root()))
    key = run_key(sid)
    entry = root / sid / key
    with _wait_for_lock(entry):
        marker = entry / MARKER
        if marker.is_file():
            doc = json.loads(marker.read_text())
            if doc.get("key") == key:
                yield doc, entry / "run", True
                return
        result: dict = {}

        def write(stage: pathlib.Path) -> None:
            doc, store = produce(stage / "run")
            doc = {**doc, "key": key, "scenario": sid}
            if not store:
                raise _NotStored(doc)
            text = json.dumps(doc, default=str)
            (stage / MARKER).write_text(text)
            result["doc"] = json.loads(text)

        try:
            staged_write(entry, write, owned=("run",), marker=MARKER)
        except _NotStored as exc:
            result["doc"] = exc.doc
        else:
            _prune(root / sid, keep=key)
        stored = (entry / MARKER).is_file()
        yield result["doc"], entry / "run" if stored else None, False


def _prune(scenario_dir: pathlib.Path, keep: str) -> None:
    """Remove the entries of other keys (older code) that no process is using."""
    for old in scenario_dir.iterdir():
        if old.name == keep or old.name.startswith(".") or not old.is_dir():
            continue
        try:
            with locked_output_dir(old):
                shutil.rmtree(old, ignore_errors=True)
        except OutputBusyError:
            continue
