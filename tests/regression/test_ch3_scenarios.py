"""The chapter-3 scenarios run small on the engine, pass their checks and write their outputs."""

import json

import numpy as np
import pytest
import scipy.linalg

from l1coord import scenarios
from l1coord.cli import main

SMALL = {"ch3-ltv-stabilize": 6.0, "ch3-ltv-track": 8.0, "ch3-ltv-estimate": 8.0}


@pytest.fixture(scope="module")
def outcomes():
    return {sid: scenarios.run(scenarios.make(sid, t_final=tf)) for sid, tf in SMALL.items()}


@pytest.mark.parametrize("sid", list(SMALL))
def test_scenario_checks_pass_and_outputs_written(outcomes, sid, tmp_path):
    out = outcomes[sid]
    assert out.status == "success", out.message
    for desc, measured, ok in out.spec.checks(out):
        assert ok, f"{desc}: {measured}"
    paths = scenarios.write_outputs(out, tmp_path)
    for name in out.spec.outputs:
        assert (tmp_path / name).is_file(), name
        assert name in paths
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["scenario"] == sid and doc["status"] == "success"
    assert "example" in doc["spec"]["our_choice"]


@pytest.mark.parametrize("sid", list(SMALL))
def test_cli_runs_scenario(sid, tmp_path):
    assert (
        main(
            [
                "run",
                sid,
                "--set",
                "t_final=2.0",
                "--out",
                str(tmp_path / sid),
                "--quiet",
                "--no-figures",
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / sid / "metrics.json").read_text())
    assert doc["spec"]["parameters"]["t_final"] == 2.0


def test_datasets_have_case_dimension(outcomes):
    ds = outcomes["ch3-ltv-stabilize"].dataset
    assert list(ds["case"].values) == ["ltv", "no_cancellation", "frozen"]
    assert ds["x"].dims == ("case", "time", "state") and "u" in ds and "time" in ds.coords
    est = outcomes["ch3-ltv-estimate"].dataset
    assert list(est["case"].values) == ["estimate", "known", "no_estimator"]
    # the estimator runs only in its case
    assert np.all(est["d_hat"].sel(case="known").values == 0.0)


def test_frozen_time_counterexample_matches_closed_form(outcomes):
    # Markus-Yamabe: the frozen-time gain is zero and x = e^(t/2) (cos t, -sin t)
    ds = outcomes["ch3-ltv-stabilize"].dataset
    t = ds["time"].values
    x = ds["counterexample_x"].sel(counterexample_case="frozen").values
    np.testing.assert_allclose(x[:, 0], np.exp(t / 2) * np.cos(t), atol=1e-8 * np.exp(t[-1] / 2))
    np.testing.assert_allclose(x[:, 1], -np.exp(t / 2) * np.sin(t), atol=1e-8 * np.exp(t[-1] / 2))
    # LTV design: xi = T x obeys xi' = companion(p) xi exactly (up to the O(h) hold of u)
    xi = ds["counterexample_xi"].sel(counterexample_case="ltv").values
    p = ds["counterexample_desired"].values
    C = np.array([[0.0, 1.0], [-p[0], -p[1]]])
    want = np.array([scipy.linalg.expm(C * tk) @ xi[0] for tk in t])
    assert np.abs(xi - want).max() < 1e-2 * np.abs(xi[0]).max()
    assert np.linalg.norm(xi[-1]) < np.linalg.norm(xi[0])


def test_tracking_error_grows_with_rate_of_variation(outcomes):
    ds = outcomes["ch3-ltv-track"].dataset
    t = ds["time"].values
    rates = ds["rate"].values
    after = t >= ds.attrs["transient"]
    err = np.abs(ds["tracking_error_sweep"].values[:, after]).max(axis=1)
    assert np.all(np.diff(rates) > 0) and np.all(np.diff(err) > 0)
    # the stated bound is O(rate): the error is small for slow variation
    assert err[0] < err[-1] / 5
    bound = np.abs(ds["error_bound_sweep"].values)
    assert np.all(np.abs(ds["tracking_error_sweep"].values) <= bound + 1e-9)


def test_monte_carlo_seed_draws_parameters():
    spec = scenarios.make("ch3-ltv-estimate", t_final=1.0)
    a = scenarios.run(spec, seed=3)
    b = scenarios.run(spec, seed=3)
    drawn = a.metrics["sampled_parameters"]
    assert drawn == b.metrics["sampled_parameters"] and drawn["disturbance_scale"] != 1.0
    np.testing.assert_array_equal(a.dataset["x"].values, b.dataset["x"].values)
