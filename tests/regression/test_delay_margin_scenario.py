"""Scenario l1-delay-margin (quick variant): its expected properties hold, its dataset
carries the metrics' margins, and it writes its figure."""

import numpy as np
import pytest

from l1coord import scenarios

pytestmark = pytest.mark.scenario("l1-delay-margin")  # on the worker of its conformance run


def test_quick_delay_margin_study(tmp_path, quick_outcome):
    spec = scenarios.get("l1-delay-margin").quick_spec()
    out = quick_outcome("l1-delay-margin")  # the session's quick run (shared, read only)
    assert out.status == "success", out.message
    for desc, measured, ok in spec.checks(out):
        assert ok, f"{desc}: {measured}"
    m = out.metrics
    np.testing.assert_array_equal(
        out.dataset["ch2_l1_margin_k"].values, [r["margin_s"] for r in m["ch2"]["l1_over_k"]]
    )
    np.testing.assert_array_equal(
        out.dataset["sf_mrac_margin_gamma"].values,
        [r["margin_s"] for r in m["state_feedback"]["mrac_over_gamma"]],
    )
    for row in m["ch2"]["l1_over_k"] + m["state_feedback"]["mrac_over_gamma"]:
        # bisection stops at a relative width rel_tol of the bracket's upper end
        assert row["margin_s"] < row["upper_s"]
        assert row["upper_s"] * (1 - spec["rel_tol"]) <= row["margin_s"] + 1e-12
    assert set(m["trends"].values()) <= {"rises", "falls", "is not monotone", "is constant"}
    paths = scenarios.write_outputs(out, tmp_path)
    assert (tmp_path / "figures" / "fig_delay_margin.png").stat().st_size > 0
    assert "figures/fig_delay_margin.png" in paths
