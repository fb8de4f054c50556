"""A stored point file that is not a valid record is recomputed, with a warning naming it."""

import json

import numpy as np
import pytest

from l1coord.sweeps import PointFileWarning, SweepSpec, run_sweep

SWEEP = SweepSpec(scenario="ch2-mimo", grid={"k": [80.0]}, params=dict(t_final=0.05, T_s=1e-4))


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    res = run_sweep(SWEEP, out, executor="serial", study=False)
    (point,) = (out / "points").glob("*.json")
    return out, point, point.read_text(), res.dataset


def _corrupt(text: str, how: str) -> str:
    rec = json.loads(text)
    name = next(k for k, v in rec["metrics"].items() if not isinstance(v, list))
    if how == "metric text":
        rec["metrics"][name] = "abc"
    elif how == "metric table":
        rec["metrics"][name] = {"a": 1.0}
    elif how == "metric list of text":
        rec["metrics"][name] = ["a", "b"]
    elif how == "metrics list":
        rec["metrics"] = [1.0, 2.0]
    elif how == "status number":
        rec["status"] = 3
    elif how == "not json":
        return text[: len(text) // 2]
    return json.dumps(rec)


@pytest.mark.parametrize(
    "how",
    [
        "metric text",
        "metric table",
        "metric list of text",
        "metrics list",
        "status number",
        "not json",
    ],
)
def test_bad_point_file_is_recomputed_with_a_warning(stored, how):
    out, point, good, first = stored
    point.write_text(_corrupt(good, how))
    with pytest.warns(PointFileWarning, match=point.name):
        res = run_sweep(SWEEP, out, executor="serial", study=False)
    assert res.n_skipped == 0  # recomputed, not trusted
    for name in first.data_vars:
        np.testing.assert_array_equal(res.dataset[name].values, first[name].values)
    assert json.loads(point.read_text())["metrics"] == json.loads(good)["metrics"]


def test_valid_point_file_is_reused_without_warning(stored):
    out, point, good, _ = stored
    point.write_text(good)
    res = run_sweep(SWEEP, out, executor="serial", study=False)
    assert res.n_skipped == 1
