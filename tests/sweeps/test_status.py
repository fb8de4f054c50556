"""A failed or diverged run is recorded with its status and message; the sweep goes on."""

import numpy as np
import pytest
from _sweep_helpers import SHORT, assert_same_results

from l1coord.sweeps import SweepSpec, run_sweep


@pytest.mark.parametrize("batch_size", [1, 6])
def test_diverged_and_invalid_points_are_recorded_per_run(tmp_path, batch_size):
    sw = SweepSpec("ch2-mimo", grid={"b_m": ["1,5", "-1,5"], "k": [80, -1]}, seeds=2, params=SHORT)
    res = run_sweep(sw, tmp_path, executor="serial", batch_size=batch_size)
    ds = res.dataset
    assert res.n_runs == 8 and res.n_failed == 6
    status = ds["status"]
    assert (status.sel(b_m="1.0,5.0", k=80.0) == "success").all()
    assert (status.sel(b_m="-1.0,5.0", k=80.0) == "diverged").all()
    assert (status.sel(k=-1.0) == "failed").all()
    msg = ds["message"]
    assert all("diverged at t =" in str(m) for m in msg.sel(b_m="-1.0,5.0", k=80.0).values)
    assert all(
        "argument 'k': expected a positive number, got -1.0" in str(m)
        for m in msg.sel(k=-1.0).values.ravel()
    )
    assert (msg.sel(b_m="1.0,5.0", k=80.0) == "").all()
    err = ds["max_abs_y_minus_y_des_after_transient"]
    assert np.isfinite(err.sel(b_m="1.0,5.0", k=80.0)).all()
    assert np.isnan(err.sel(k=-1.0)).all()
    # a failure does not end the sweep: every run is stored
    assert len(list((tmp_path / "points").glob("*.json"))) == 8


def test_batched_and_one_by_one_failures_agree(tmp_path):
    sw = SweepSpec("ch2-mimo", grid={"k": [-1, 80], "b_m": ["-1,5", "1,5"]}, seeds=2, params=SHORT)
    one = run_sweep(sw, tmp_path / "one", executor="serial", batch_size=1)
    many = run_sweep(sw, tmp_path / "many", executor="serial", batch_size=8)
    assert many.n_tasks == 1 and one.n_tasks == 8
    assert_same_results(one.dataset, many.dataset)
