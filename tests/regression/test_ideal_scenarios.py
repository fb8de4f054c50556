"""Ideal-network scenarios: quick variants meet their checks, write every declared output
(netCDF variables and dims, figures, a valid GIF of the requested length), and run from the CLI."""

import json

import numpy as np
import pytest
import xarray as xr
from PIL import Image

from l1coord import cli, scenarios
from l1coord.errors import ShapeError, ValidationError
from l1coord.plotting.network import Obstacles, animate_network, proximity_edges
from l1coord.scenarios.ideal import DEFAULT_SEED, initial_rng, obstacle_clearance

IDS = ["flocking-ideal", "flocking-obstacles", "consensus-ideal", "leader-ideal", "formation-ideal"]
WITH_LEADER = {"flocking-ideal", "flocking-obstacles", "leader-ideal", "formation-ideal"}
MAX_GIF_BYTES = 5_000_000

pytestmark = pytest.mark.scenario  # each scenario's tests share a worker with its others


def _cli_args(spec):
    out = []
    for key, val in spec.quick.items():
        text = ",".join(map(str, val)) if isinstance(val, tuple) else str(val)
        out += ["--set", f"{key}={text}"]
    return out


def _leaves(tree):
    if isinstance(tree, dict):
        for v in tree.values():
            yield from _leaves(v)
    else:
        yield tree


@pytest.mark.parametrize("sid", IDS)
def test_quick_variant_passes_checks_and_cli_writes_outputs(sid, tmp_path):
    spec = scenarios.get(sid).quick_spec()
    outcome = scenarios.run(spec, None)
    assert outcome.status == "success", outcome.message
    checks = spec.checks(outcome)
    assert len(checks) >= 2
    failed = [c for c in checks if not c[2]]
    assert not failed, failed

    out = tmp_path / "run"
    assert cli.main(["run", sid, "--out", str(out), "--quiet", *_cli_args(scenarios.get(sid))]) == 0
    for rel in spec.outputs:
        assert (out / rel).is_file(), rel
    with xr.open_dataset(out / "result.nc") as ds:
        n, t = spec["n_agents"], ds.sizes["time"]
        assert ds["q"].dims == ds["p"].dims == ("time", "agent", "axis")
        assert ds["q"].shape == (t, n, 2)
        assert t == round(spec["t_final"] / spec["h"]) // spec["record_every"] + 1
        if sid in WITH_LEADER:
            assert ds["q_leader"].dims == ds["p_leader"].dims == ("time", "axis")
        else:
            assert "q_leader" not in ds
        if sid.startswith("flocking"):
            assert ds.attrs["proximity_radius"] == pytest.approx(1.2 * spec["d"])
        else:
            A = ds["adjacency"].values
            assert A.shape == (n, n) and np.array_equal(A, A.T) and A.trace() == 0
        if sid == "flocking-obstacles":
            assert ds["sphere_radius"].size == len(spec["spheres"]) // 3
            assert ds["wall_normal"].shape == (2, 2)
        params = json.loads(ds.attrs["parameters"])
        assert params["t_final"] == spec["t_final"]
        # the file holds the same trajectory as the in-process run
        np.testing.assert_array_equal(ds["q"].values, outcome.dataset["q"].values)
        names = [k for k in ds.data_vars if k.startswith("metric_")]
        assert names and all(ds[k].dims == ("time",) for k in names)
        series = {k[len("metric_") :]: ds[k].values for k in names}
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "success"
    # metrics.json holds the final and initial values of every series, no series itself
    assert set(doc["metrics"]["final"]) >= set(series)
    assert set(doc["metrics"]["initial"]) == set(series)
    for name, val in doc["metrics"]["final"].items():
        if name in series and np.isfinite(series[name][-1]):
            assert val == pytest.approx(float(series[name][-1]))
    assert "over_time" not in doc["metrics"]
    assert not any(isinstance(v, list) and len(v) > 8 for v in _leaves(doc["metrics"]))

    gif = out / "figures" / "animation.gif"
    assert gif.stat().st_size < MAX_GIF_BYTES
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == spec["animation_frames"]


def test_seeds_are_reproducible_and_documented_default():
    spec = scenarios.get("consensus-ideal").quick_spec()
    a, b = scenarios.run(spec, None), scenarios.run(spec, None)
    np.testing.assert_array_equal(a.dataset["q"].values, b.dataset["q"].values)
    # seed None draws the initial state from the documented default seed
    rng = initial_rng(None)
    q0 = rng.normal(scale=spec["spread"], size=(spec["n_agents"], 2))
    np.testing.assert_array_equal(a.dataset["q"].values[0], q0)
    assert a.dataset.attrs["initial_condition_seed"] == DEFAULT_SEED
    c = scenarios.run(spec, 3)
    sampled = c.metrics["sampled_parameters"]["spread"]
    assert 2.0 <= sampled <= 8.0 and sampled != spec["spread"]
    assert not np.array_equal(c.dataset["q"].values[0], a.dataset["q"].values[0])
    np.testing.assert_array_equal(scenarios.run(spec, 3).dataset["q"].values, c.dataset["q"].values)


def test_obstacle_clearance_closed_form():
    obs = Obstacles([[0.0, 0.0]], [1.0], [[0.0, -5.0]], [[0.0, 1.0]])
    q = np.array([[3.0, 0.0], [0.0, -4.5]])
    assert obstacle_clearance(q, obs) == pytest.approx(0.5)  # 0.5 above the wall
    assert obstacle_clearance(np.array([[2.0, 0.0]]), obs) == pytest.approx(1.0)
    assert obstacle_clearance(np.stack([q, q + [0, 10]]), obs).shape == (2,)


def test_animate_network_with_ghosts_is_reusable_and_atomic(tmp_path):
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 30)
    q = rng.normal(size=(30, 5, 2)).cumsum(0) * 0.1
    ghosts = q + 0.2
    path = animate_network(
        tmp_path / "a.gif",
        t,
        q,
        ghosts=ghosts,
        radius=1.0,
        leader=q.mean(axis=1),
        frames=7,
        fps=5,
        title="ghosts",
    )
    with Image.open(path) as im:
        assert im.n_frames == 7
    with pytest.raises(ShapeError):
        animate_network(tmp_path / "b.gif", t, q, ghosts=ghosts[:, :4], frames=3, fps=5)
    with pytest.raises(ValidationError):
        animate_network(
            tmp_path / "b.gif", t, q, frames=3, fps=5, radius=1.0, adjacency=np.ones((5, 5))
        )

    def broken(_):
        raise RuntimeError("edges failed")

    with pytest.raises(RuntimeError):
        animate_network(tmp_path / "c.gif", t, q, edges_fn=broken, frames=3, fps=5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]  # nothing half-written
    pairs = proximity_edges(1.0)(np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0]]))
    assert pairs.tolist() == [[0, 1]]


def test_bad_scenario_values_are_refused():
    with pytest.raises(ValidationError, match="triples"):
        scenarios.run(scenarios.make("flocking-obstacles", spheres=(1.0, 2.0)), None)
    with pytest.raises(ValidationError, match="informed"):
        scenarios.run(scenarios.make("leader-ideal", informed=0), None)
    with pytest.raises(ValidationError, match="n_agents"):
        scenarios.run(scenarios.make("formation-ideal", n_agents=2), None)
