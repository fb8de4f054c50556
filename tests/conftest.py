"""Test configuration: one shared Numba cache directory for the whole suite.

Numba reads NUMBA_CACHE_DIR when it is first imported, so this runs before any
l1coord import.  Subprocesses started by tests inherit the same variables.

The cache of quick scenario runs (``L1COORD_RUN_CACHE``, shared by the docs build
and ``l1coord reproduce --quick``) is a fresh directory per test session, shared by
the session's xdist workers: every quick scenario runs once per session, never
reused from an earlier one.

The suite runs on pytest-xdist (``-n auto --dist loadgroup`` in ``pyproject.toml``),
every test in a group of :func:`pytest_collection_modifyitems`: the tests of one
file stay on one worker, so a module-scoped fixture (the documentation build, for
one) is built once, except the tests about one scenario (marked ``scenario``),
which are gathered from every file onto one worker, so the scenario's loops are
compiled and its quick run made once in one process, not in two at a time.
"""

import os
import pathlib

import pytest

_ROOT = pathlib.Path(__file__).resolve().parent.parent
_CACHE = pathlib.Path(os.environ.get("L1COORD_TEST_CACHE", _ROOT / ".numba_cache"))
os.environ.setdefault("NUMBA_CACHE_DIR", str(_CACHE / "numba"))
os.environ.setdefault("L1COORD_CACHE_DIR", str(_CACHE / "loops"))
os.environ.setdefault("MPLBACKEND", "Agg")
# small dense matrices (matrix exponentials of 2x2..10x10) are far faster single-threaded
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Property tests explore new examples locally; in CI they replay a fixed sequence, so a
# submission's result does not depend on the draw.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


def _scenario_of(item) -> str | None:
    """The scenario a test is about: ``@pytest.mark.scenario("id")``, or, for a test
    of a module or class marked ``scenario`` without an id, its ``sid`` parameter."""
    for mark in item.iter_markers("scenario"):
        if mark.args:
            return str(mark.args[0])
        params = getattr(getattr(item, "callspec", None), "params", {})
        if "sid" in params:
            return str(params["sid"])
    return None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Put every test in an xdist group: its scenario's (see :func:`_scenario_of`), or
    its file's (what ``--dist loadfile`` would do)."""
    for item in items:
        sid = _scenario_of(item)
        group = f"scenario:{sid}" if sid is not None else item.nodeid.split("::", 1)[0]
        item.add_marker(pytest.mark.xdist_group(name=group))


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per core, at most four (each worker compiles loops and
    holds up to about 2 GB while the framework scenarios run)."""
    return max(1, min(os.cpu_count() or 1, 4))


@pytest.fixture(scope="session", autouse=True)
def _session_run_cache(tmp_path_factory):
    """Point the quick-run cache at a directory of this session (subprocesses inherit it).

    Under pytest-xdist every worker has its own base temporary directory inside the
    session's; the cache goes beside them, so the workers share it (its entries are
    written under a lock, see ``l1coord._runcache``).
    """
    before = os.environ.get("L1COORD_RUN_CACHE")
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    runs = base / "scenario-runs"
    runs.mkdir(exist_ok=True)
    os.environ["L1COORD_RUN_CACHE"] = str(runs)
    yield
    if before is None:
        os.environ.pop("L1COORD_RUN_CACHE", None)
    else:
        os.environ["L1COORD_RUN_CACHE"] = before


_QUICK_OUTCOMES: dict = {}


@pytest.fixture(scope="session")
def quick_outcome():
    """``quick_outcome(sid, seed=None)``: the quick variant's outcome, run once per session.

    For tests that only read an outcome (checks, metrics, datasets, written files):
    the conformance test's first run of a scenario is the one the scenario's own
    regression tests assert on.  Never modify the returned outcome.
    """
    from l1coord import scenarios

    def get(sid: str, seed=None):
        if (sid, seed) not in _QUICK_OUTCOMES:
            _QUICK_OUTCOMES[sid, seed] = scenarios.run(scenarios.get(sid).quick_spec(), seed)
        return _QUICK_OUTCOMES[sid, seed]

    return get
