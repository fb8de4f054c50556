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
    np.testing.assert_allclose(default_run.metrics["output_amplitude_last_period"], 1.0, atol=0.01)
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
    cosine = scenarios.run(scenarios.make("ch2-mimo", t_final=2.0, T_s=1e-4, reference="cosine"))

    def initial_error(o):
        ds = o.dataset
        early = ds["time"].values < 0.2
        return float(np.max(np.abs(ds["y"].values[early] - ds["r"].values[early])))

    print("initial max |y - r|: sine", initial_error(sine), "cosine", initial_error(cosine))
    assert initial_error(cosine) > 0.5 > 10 * initial_error(sine)


def _axis(lo, hi, step=5.0):
    """The axis a plotting program draws around [lo, hi] with ticks every ``step``."""
    return float(np.floor(lo / step) * step), float(np.ceil(hi / step) * step)


@pytest.mark.parametrize(
    "overrides,expected_range",
    [
        ({}, (-3.3, 5.3)),
        ({"k_g": "printed"}, (-0.7, 0.7)),
        ({"reference": "cosine"}, (-46.3, 100.0)),
        ({"reference": "cosine", "k_g": "printed"}, (-9.4, 100.0)),
    ],
)
def test_no_printed_setting_reproduces_the_axis_of_figure_2_4_3(
    default_run, overrides, expected_range
):
    out = default_run if not overrides else scenarios.run(scenarios.make("ch2-mimo", **overrides))
    lo, hi = out.metrics["u_range"]
    # the ranges the notes state (to their one decimal)
    assert lo == pytest.approx(expected_range[0], abs=0.05)
    assert hi == pytest.approx(expected_range[1], abs=0.05)
    assert _axis(lo, hi) != (-10.0, 25.0)


def test_a_nonzero_initial_output_comes_close_to_figure_2_4_3(default_run):
    out = scenarios.run(scenarios.make("ch2-mimo", y0=(-1.5, 0.2)))
    m = out.metrics
    lo, hi = m["u_range"]
    assert (round(lo, 1), round(hi, 1)) == (-9.5, 22.6)
    assert _axis(lo, hi) == (-10.0, 25.0)
    assert max(abs(v) for v in m["x3_range"] + m["x4_range"]) <= 1.5
    # the initial output error is large, and the tracking after the transient is unchanged
    y, r = out.dataset["y"].values, out.dataset["r"].values
    assert np.abs(y[0] - r[0]).max() == pytest.approx(1.5)
    np.testing.assert_allclose(
        m["max_abs_y_minus_r_after_transient"],
        default_run.metrics["max_abs_y_minus_r_after_transient"],
        rtol=0.02,
    )
    # the plant starts where y0 says, with the internal states at rest
    np.testing.assert_array_equal(out.dataset["x"].values[0], [-1.5, 0.2, 0.0, 0.0])
