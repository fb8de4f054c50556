"""The ch2-mimo scenario reproduces section 2.4's figures, reduced to scalars."""

import numpy as np
import pytest

from l1coord import scenarios


@pytest.fixture(scope="module")
def default_run():
    return scenarios.run(scenarios.get("ch2-mimo"))


def test_outputs_track_reference_after_two_seconds(default_run):
    m = default_run.metrics
    assert default_run.status == "success"
    assert max(m["max_abs_y_minus_r_after_transient"]) < 0.01


def test_internal_states_and_controls_within_figure_ranges(default_run):
    m = default_run.metrics
    assert -1.5 <= min(m["x3_range"] + m["x4_range"]) and max(m["x3_range"] + m["x4_range"]) <= 1.5
    assert m["u_range"][0] >= -10.0 and m["u_range"][1] <= 25.0
    # the internal dynamics are excited (x4 is driven by u2), not trivially zero
    assert max(abs(v) for v in m["x4_range"]) > 0.5


def test_figure_reduced_to_scalars(default_run):
    ds = default_run.dataset
    t = ds["time"].values
    y = ds["y"].values
    # figure 2.4.1: unit-amplitude sinusoids at 1 rad/s, in phase with r = sin(t)
    np.testing.assert_allclose(default_run.metrics["output_amplitude_last_period"], 1.0,
                               atol=0.01)
    late = t > 2.0
    for i in range(2):
        c = np.corrcoef(y[late, i], np.sin(t[late]))[0, 1]
        assert c > 0.9999
    assert all(ok for _, _, ok in scenarios.get("ch2-mimo").checks(default_run))


def test_printed_feedforward_gain_gives_a_fifth_on_channel_two():
    # section 2.4 prints k_g = -B_m^-1 A_m: with u = ... + B_m^-1 k_g r, y2 -> r/5 for
    # B_m = diag(1, 5)
    out = scenarios.run(scenarios.make("ch2-mimo", k_g="printed", t_final=6.0, T_s=1e-4))
    amp = out.metrics["output_amplitude_last_period"]
    assert abs(amp[0] - 1.0) < 0.02
    assert abs(amp[1] - 0.2) < 0.01


def test_cosine_reference_has_a_large_initial_error():
    sine = scenarios.run(scenarios.make("ch2-mimo", t_final=2.0, T_s=1e-4))
    cosine = scenarios.run(scenarios.make("ch2-mimo", t_final=2.0, T_s=1e-4,
                                          reference="cosine"))
    def initial_error(o):
        ds = o.dataset
        early = ds["time"].values < 0.2
        return float(np.max(np.abs(ds["y"].values[early] - ds["r"].values[early])))
    print("initial max |y - r|: sine", initial_error(sine), "cosine", initial_error(cosine))
    assert initial_error(cosine) > 0.5 > 10 * initial_error(sine)
