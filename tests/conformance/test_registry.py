"""Conformance over the registry: every scenario runs small, is deterministic for a seed,
cites what it reproduces, and writes every output it declares."""

import json

import numpy as np
import pytest

from l1coord import scenarios

IDS = scenarios.ids()

pytestmark = pytest.mark.scenario  # each scenario's tests share a worker with its others


@pytest.mark.parametrize("sid", IDS)
def test_spec_is_complete(sid):
    spec = scenarios.get(sid)
    assert spec.title and spec.chapter and spec.reproduces
    assert "result.nc" in spec.outputs and "metrics.json" in spec.outputs
    assert spec.quick, "every scenario declares a quick variant"
    for p in spec.params.values():
        assert p.doc


@pytest.mark.parametrize("sid", IDS)
def test_runs_small_deterministically_and_writes_outputs(sid, tmp_path, quick_outcome):
    spec = scenarios.get(sid).quick_spec()
    seed = 5 if spec.uncertain else None
    a = quick_outcome(sid, seed)  # the session's run, which regression tests also read
    b = scenarios.run(spec, seed)  # an independent second run
    assert a.status == "success", a.message
    for name in a.dataset.data_vars:
        np.testing.assert_array_equal(a.dataset[name].values, b.dataset[name].values, err_msg=name)
    paths = scenarios.write_outputs(a, tmp_path)
    for rel in spec.outputs:
        assert (tmp_path / rel).is_file(), rel
        assert (tmp_path / rel).stat().st_size > 0
    assert set(spec.outputs) <= set(paths)
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["scenario"] == sid and doc["status"] == "success" and doc["seed"] == seed
    if spec.checks is not None:
        assert spec.checks(a), "checks return at least one expected property"
