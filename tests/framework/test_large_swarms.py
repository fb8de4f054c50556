"""Large uncertain swarms: ch6-flocking-large / -huge and figures that stay legible."""

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.errors import ValidationError
from l1coord.metrics import min_distance
from l1coord.plotting.framework import (
    MAX_DRAWN_AGENTS,
    drawn_agents,
    plot_controls,
    plot_real_and_ideal,
    plot_tracking_errors,
    tracker_animation,
)
from l1coord.plotting.network import animate_network


def test_large_scenarios_declare_size_multirate_and_parallel():
    for sid, n in (("ch6-flocking-large", 1_000), ("ch6-flocking-huge", 10_000)):
        spec = scenarios.get(sid)
        assert spec["n_agents"] == n and spec["ideal_every"] == 10
        assert spec["parallel"] == "auto" and spec["trackers"] == "l1+nominal"
        assert spec["h"] is None and spec["T_s"] == 1e-4 and spec["t_final"] == 10.0
    # the quick reproduction keeps the 1,000 agents of ch6-flocking-large
    assert scenarios.get("ch6-flocking-large").quick_spec()["n_agents"] == 1_000


@pytest.mark.scenario("ch6-flocking-large")
def test_quick_large_swarm_passes_its_checks_and_l1_beats_nominal(quick_outcome):
    out = quick_outcome("ch6-flocking-large", 5)  # the conformance test's run
    assert out.status == "success", out.message
    spec = scenarios.get("ch6-flocking-large")
    checks = spec.checks(out)
    assert checks and all(ok for _, _, ok in checks), [c for c in checks if not c[2]]
    ds = out.dataset
    assert tuple(ds["tracker"].values) == ("l1", "nominal")
    assert ds.sizes["agent"] == 1_000
    # recomputed from the dataset: tracking errors and the final minimum distance
    err = {
        k: np.linalg.norm(
            ds["q"].sel(tracker=k).values[-1] - ds["q_ideal"].sel(tracker=k).values[-1], axis=-1
        ).max()
        for k in ("l1", "nominal")
    }
    assert err["l1"] < 0.05 and err["nominal"] > 3 * err["l1"]
    ideal = min_distance(ds["q_ideal"].sel(tracker="l1").values[-1])
    dev = {k: abs(min_distance(ds["q"].sel(tracker=k).values[-1]) - ideal) for k in err}
    assert dev["l1"] <= 0.01 and dev["nominal"] > dev["l1"]


def test_drawn_agents_are_all_or_an_even_subset():
    np.testing.assert_array_equal(drawn_agents(7), np.arange(7))
    sub = drawn_agents(10_000)
    assert sub.size == MAX_DRAWN_AGENTS and sub[0] == 0 and sub[-1] == 9_999
    assert np.all(np.diff(sub) > 0)
    gaps = np.diff(sub)
    assert gaps.max() - gaps.min() <= 1  # evenly spaced


def _swarm(n=MAX_DRAWN_AGENTS + 50, t=6, seed=0):
    rng = np.random.default_rng(seed)
    qi = np.cumsum(rng.normal(size=(t, n, 2)), axis=0) + 7.0 * rng.normal(size=(1, n, 2))
    return np.linspace(0, 1, t), qi + 0.01 * rng.normal(size=qi.shape), qi


def test_large_swarm_figures_are_written(tmp_path):
    t, q, qi = _swarm()
    e = np.linalg.norm(q - qi, axis=-1)
    paths = [
        plot_real_and_ideal(tmp_path / "traj.png", {"l1": q, "nominal": q + 0.1}, qi),
        plot_tracking_errors(tmp_path / "err.png", t, {"l1": e, "nominal": 2 * e}),
        plot_controls(tmp_path / "u.png", t, {"l1": q, "nominal": qi}),
    ]
    for p in paths:
        assert p.is_file() and p.stat().st_size > 1000


def test_large_swarm_animation_draws_dots_without_edges_or_ghosts(tmp_path):
    t, q, qi = _swarm()
    values = {"animation_frames": 3, "animation_fps": 5.0}
    small = tracker_animation(
        t, q[:, :20], qi[:, :20], None, values=values, tracker="l1", title="x", radius=8.4
    )
    assert small["ghosts"] is not None and small["radius"] == 8.4
    big = tracker_animation(t, q, qi, None, values=values, tracker="l1", title="x", radius=8.4)
    assert big["ghosts"] is None and "radius" not in big
    assert 0.5 <= big["marker_size"] < 4.0
    path = animate_network(tmp_path / "a.gif", **big)
    assert path.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    with pytest.raises(ValidationError, match="marker_size"):
        animate_network(tmp_path / "b.gif", t, q, marker_size=0.0)
