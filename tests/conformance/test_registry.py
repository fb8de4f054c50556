"""Conformance over the registry: every scenario runs small, is deterministic for a seed,
cites what it reproduces, and writes every output it declares."""

import json

import numpy as np
import pytest

from l1coord import reproduce, scenarios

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
def test_runs_small_deterministically_and_writes_outputs(sid, quick_outcome):
    spec = scenarios.get(sid).quick_spec()
    seed = 5 if spec.uncertain else None
    a = quick_outcome(sid, seed)  # the session's run, which regression tests also read
    b = scenarios.run(spec, seed)  # an independent second run
    assert a.status == "success", a.message
    for name in a.dataset.data_vars:
        np.testing.assert_array_equal(a.dataset[name].values, b.dataset[name].values, err_msg=name)
    if "sampled_parameters" in a.metrics:
        assert a.metrics["sampled_parameters"] == b.metrics["sampled_parameters"]
    if spec.checks is not None:
        assert spec.checks(a), "checks return at least one expected property"
    # the outputs: the session's quick run in the run cache (seed None), the one that
    # `l1coord reproduce --quick` and the documentation build read (tests/conftest.py)
    with reproduce._quick_entry(sid, outcome=a if seed is None else None) as (doc, run, _):
        assert doc["status"] == "success", doc["message"]
        for rel in spec.outputs:
            assert (run / rel).is_file(), rel
            assert (run / rel).stat().st_size > 0
        assert set(spec.outputs) <= set(doc["files"])
        metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["scenario"] == sid and metrics["status"] == "success"
    assert metrics["seed"] is None
