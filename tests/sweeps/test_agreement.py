"""Serial, local-cluster and batch modes give identical results, run by run."""

import numpy as np
import pytest
from _sweep_helpers import SHORT, assert_same_results

from l1coord import scenarios
from l1coord.sweeps import SweepSpec, make_tasks, run_sweep, run_task

SWEEP = SweepSpec(
    "ch2-mimo", grid={"k": [40, 80], "a_m": [-100, -60]}, seeds=3, base_seed=11, params=SHORT
)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The serial, one-run-per-task result."""
    res = run_sweep(SWEEP, tmp_path_factory.mktemp("serial"), executor="serial", batch_size=1)
    assert res.n_tasks == 12 and res.n_failed == 0
    return res.dataset


def test_serial_batches_equal_serial_runs(reference, tmp_path):
    res = run_sweep(SWEEP, tmp_path, executor="serial", batch_size=12)
    assert res.n_tasks == 1
    assert_same_results(res.dataset, reference)
    # the runs differ from each other: the comparison is not trivially true
    err = reference["max_abs_y_minus_y_des_after_transient"].values
    assert np.unique(err).size == err.size


def test_one_batch_spans_grid_points_that_share_the_loop(monkeypatch):
    from l1coord.scenarios import ch2

    sizes = []
    real = ch2.simulate_batch

    def spy(cases, **options):
        sizes.append(len(cases))
        return real(cases, **options)

    monkeypatch.setattr(ch2, "simulate_batch", spy)
    todo = [
        (f"key{i}", {**SHORT, "k": k}, s)
        for i, (k, s) in enumerate([(40.0, 1), (40.0, 2), (80.0, 1), (80.0, 2)])
    ]
    (task,) = make_tasks(SWEEP, todo, 4)
    recs = run_task(task)
    assert sizes == [4]  # two grid points, one compiled loop
    singles = [scenarios.run(scenarios.make("ch2-mimo", **o), s) for _, o, s in todo]
    for rec, out in zip(recs, singles):
        assert rec["status"] == "success"
        assert (
            rec["metrics"]["max_abs_y_minus_y_des_after_transient"]
            == out.metrics["max_abs_y_minus_y_des_after_transient"]
        )
    assert recs[0]["metrics"] != recs[2]["metrics"]
    sizes.clear()
    mixed = [(f"m{i}", {**SHORT, "T_s": ts}, 1) for i, ts in enumerate([1e-4, 2e-4])]
    (task,) = make_tasks(SWEEP, mixed, 2)
    assert [r["status"] for r in run_task(task)] == ["success", "success"]
    assert sizes == [1, 1]  # different T_s: separate loops


@pytest.mark.slow
def test_local_cluster_with_and_without_batches_equals_serial(reference, tmp_path):
    one = run_sweep(SWEEP, tmp_path / "one", executor="local", n_workers=2, batch_size=1)
    assert one.executor == "local" and one.n_tasks == 12
    assert_same_results(one.dataset, reference)
    many = run_sweep(SWEEP, tmp_path / "many", executor="local", n_workers=2)
    assert many.n_tasks < 12 and many.batch_size > 1
    assert_same_results(many.dataset, reference)
