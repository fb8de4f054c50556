"""The cache of quick scenario runs shared by ``reproduce --quick`` and the docs build."""

import dataclasses
import json
import pathlib

import pytest

from l1coord import _runcache
from l1coord import reproduce as rp
from l1coord.cli import main
from l1coord.scenarios import spec as spec_module

SID = "ch2-mimo"


def _producer(calls):
    def produce(run_dir):
        calls.append(run_dir)
        run_dir.mkdir(parents=True)
        (run_dir / "out.txt").write_text(f"run {len(calls)}")
        return {"files": ["out.txt"], "n": len(calls)}, True

    return produce


def _entries(root):
    return sorted(p.name for p in (root / SID).iterdir() if not p.name.startswith("."))


def test_a_stored_run_is_reused_until_the_code_or_a_version_changes(tmp_path, monkeypatch):
    calls = []
    with _runcache.quick_entry(SID, _producer(calls), tmp_path) as (doc, run_dir, cached):
        assert not cached and doc["n"] == 1 and doc["scenario"] == SID
        assert (run_dir / "out.txt").read_text() == "run 1"
    with _runcache.quick_entry(SID, _producer(calls), tmp_path) as (doc, run_dir, cached):
        assert cached and doc["n"] == 1 and (run_dir / "out.txt").read_text() == "run 1"
    assert len(calls) == 1 and _entries(tmp_path) == [_runcache.run_key(SID)]

    # another library version: a new key, a new run, and the old entry removed
    real = _runcache._versions
    monkeypatch.setattr(_runcache, "_versions", lambda: {**real(), "numpy": "0.0.0"})
    _runcache.source_digest.cache_clear()
    try:
        with _runcache.quick_entry(SID, _producer(calls), tmp_path) as (doc, run_dir, cached):
            assert not cached and doc["n"] == 2
        assert _entries(tmp_path) == [_runcache.run_key(SID)]
    finally:
        monkeypatch.undo()
        _runcache.source_digest.cache_clear()

    # other code (a changed source digest): not reused either
    monkeypatch.setattr(_runcache, "source_digest", lambda: "other code")
    with _runcache.quick_entry(SID, _producer(calls), tmp_path) as (doc, run_dir, cached):
        assert not cached and doc["n"] == 3


def test_the_key_follows_the_quick_parameters(monkeypatch):
    spec = spec_module._REGISTRY[SID]
    key = _runcache.run_key(SID)
    longer = {**spec.quick, "t_final": 2 * spec.quick_spec().values["t_final"]}
    monkeypatch.setitem(spec_module._REGISTRY, SID, dataclasses.replace(spec, quick=longer))
    assert _runcache.run_key(SID) != key
    monkeypatch.undo()
    assert _runcache.run_key(SID) == key


def test_docstrings_do_not_change_the_digest_but_code_does():
    a = _runcache._code_only('def f(x):\n    """Doc."""\n    return x + 1  # note\n')
    b = _runcache._code_only('def f(x):\n    """Other doc."""\n    return x + 1\n')
    c = _runcache._code_only('def f(x):\n    """Doc."""\n    return x + 2\n')
    assert a == b != c


def test_an_interrupted_run_is_not_reused(tmp_path):
    def interrupted(run_dir):
        run_dir.mkdir(parents=True)
        (run_dir / "out.txt").write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        with _runcache.quick_entry(SID, interrupted, tmp_path):
            pass
    assert not (tmp_path / SID).exists() or _entries(tmp_path) == []
    calls = []
    with _runcache.quick_entry(SID, _producer(calls), tmp_path) as (doc, run_dir, cached):
        assert not cached and len(calls) == 1


def test_a_run_that_raised_is_not_stored(tmp_path):
    calls = []

    def failed(run_dir):
        calls.append(run_dir)
        return {"files": [], "status": "failed"}, False

    for _ in range(2):
        with _runcache.quick_entry(SID, failed, tmp_path) as (doc, run_dir, cached):
            assert run_dir is None and not cached and doc["status"] == "failed"
    assert len(calls) == 2


def test_reproduce_quick_reuses_the_cached_run_and_no_cache_runs_again(tmp_path, capsys):
    cache = tmp_path / "cache"
    first = rp.reproduce(tmp_path / "a", quick=True, only=SID, cache=cache)
    second = rp.reproduce(tmp_path / "b", quick=True, only=SID, cache=cache)
    (a,), (b,) = first.scenarios, second.scenarios
    assert not a.cached and b.cached and first.passed and second.passed
    assert b.metrics == a.metrics and b.checks == a.checks and b.seconds == a.seconds
    assert [f.replace(str(tmp_path / "b"), "") for f in b.files] == [
        f.replace(str(tmp_path / "a"), "") for f in a.files
    ]
    for f in b.files:
        assert (tmp_path / "b") in pathlib.Path(f).parents
    assert json.loads((tmp_path / "b" / SID / "metrics.json").read_text())["status"] == "success"
    assert (tmp_path / "b" / SID / "result.nc").read_bytes() == (
        tmp_path / "a" / SID / "result.nc"
    ).read_bytes()
    page = (tmp_path / "b" / "index.html").read_text()
    assert "reused from the run cache" in page and "<img" in page
    assert "reused from the run cache" not in (tmp_path / "a" / "index.html").read_text()

    stored = sorted(p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file())
    assert (
        main(["reproduce", "--quick", "--no-cache", "--only", SID, "--out", str(tmp_path / "c")])
        == 0
    )
    assert "reused from the run cache" not in (tmp_path / "c" / "index.html").read_text()
    assert sorted(p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()) == stored
    capsys.readouterr()


def test_cache_argument_is_checked(tmp_path):
    from l1coord.errors import ParameterTypeError

    with pytest.raises(ParameterTypeError, match="cache"):
        rp.reproduce(tmp_path, quick=True, only=SID, cache=3)
