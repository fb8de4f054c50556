"""The chapter-4 and chapters-6-8 scenarios on the chapter-5 framework (quick variants).

Every oracle below is recomputed from the written dataset with the library's
metric functions or from first principles (not read back from metrics.json):

* L1 against nominal: under L1 a coordination metric of the real agents stays
  within a stated tolerance of the ideal network's, while under the nominal
  baseline it differs by more than a stated amount.  The nominal baseline's
  steady position offsets are about (disturbance / |a_m|) / K_q = 1 / 10 / 2 =
  0.05 m per agent for the default groups, and they differ between the
  heterogeneous agents, so the position-based metrics move by a few
  centimetres; the L1 bound at T_s = 1e-3 is a few millimetres.
* ch8: the real agents' minimum distance stays above r_s minus twice the
  measured tracking bound (pairwise distance is 1-Lipschitz in each agent).
"""

import json

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.cli import main
from l1coord.metrics import consensus_disagreement, deviation_energy, formation_error, min_distance
from l1coord.scenarios.network import polygon_shape

IDS = (
    "ch4-two-agent",
    "ch6-flocking-fixed",
    "ch6-flocking-switching",
    "ch7-consensus",
    "ch7-leader",
    "ch8-formation",
)
pytestmark = pytest.mark.scenario  # each scenario's tests share a worker with its others

AFFINE = {"ch6-flocking-switching", "ch7-consensus", "ch7-leader", "ch8-formation"}

_CACHE: dict = {}


def outcome(sid):
    if sid not in _CACHE:
        _CACHE[sid] = scenarios.run(scenarios.get(sid).quick_spec(), None)
    return _CACHE[sid]


def _final(ds, var, tracker):
    return ds[var].sel(tracker=tracker).values[-1]


def _offset_error(ds, tracker, var="q"):
    delta = np.array(json.loads(ds.attrs["delta"]))
    q = _final(ds, var, tracker)
    return float(np.linalg.norm(q[1] - q[0] - delta))


def _edges_fixed(ds):
    # the fixed neighbour sets: grid edges of the initial positions, r = 8.4
    q0 = ds["q_ideal"].sel(tracker="l1").values[0]
    dist = np.linalg.norm(q0[:, None] - q0[None], axis=-1)
    i, j = np.nonzero(np.triu(dist < 8.4, k=1))
    return np.column_stack([i, j])


def _fixed_deviation_energy(ds, var, tracker):
    e = _edges_fixed(ds)
    q = _final(ds, var, tracker)
    dist = np.linalg.norm(q[e[:, 1]] - q[e[:, 0]], axis=-1)
    return float(((dist - 7.0) ** 2).sum() / (len(e) + 1))


def _metric(sid, ds, var, tracker):
    """The compared coordination metric at the final time, from the dataset."""
    q = _final(ds, var, tracker)
    if sid == "ch4-two-agent":
        return _offset_error(ds, tracker, var)
    if sid == "ch6-flocking-fixed":
        e = _edges_fixed(ds)
        return float(np.abs(np.linalg.norm(q[e[:, 1]] - q[e[:, 0]], axis=-1) - 7.0).max())
    if sid == "ch6-flocking-switching":
        return float(min_distance(q))
    if sid == "ch7-consensus":
        return float(consensus_disagreement(q))
    if sid == "ch7-leader":
        return float(np.linalg.norm(q - ds["q_leader"].values[-1], axis=-1).max())
    n = q.shape[0]
    spec = scenarios.get(sid).quick_spec()
    return float(formation_error(q, polygon_shape(n, spec["shape_radius"])))


# (tolerance under L1, degradation under nominal), both absolute, in the metric's units
THRESHOLDS = {
    "ch4-two-agent": (0.01, 0.02),  # ||y_2 - y_1 - delta|| [m]
    "ch6-flocking-fixed": (0.01, 0.015),  # max over fixed edges of | ||q_j - q_i|| - d | [m]
    "ch6-flocking-switching": (0.01, 0.02),  # minimum inter-agent distance [m]
    "ch7-consensus": (0.01, 0.02),  # position disagreement [m]
    "ch7-leader": (0.02, 0.02),  # max_i ||q_i - q_0|| [m]
    "ch8-formation": (0.01, 0.02),  # formation error [m]
}


@pytest.mark.parametrize("sid", IDS)
def test_l1_keeps_coordination_of_ideal_network_nominal_degrades(sid):
    out = outcome(sid)
    assert out.status == "success", out.message
    ds = out.dataset
    ideal = _metric(sid, ds, "q_ideal", "l1")
    l1 = abs(_metric(sid, ds, "q", "l1") - ideal)
    nominal = abs(_metric(sid, ds, "q", "nominal") - ideal)
    tol, degrade = THRESHOLDS[sid]
    print(f"{sid}: ideal {ideal:.5g}, |L1 - ideal| {l1:.3g}, |nominal - ideal| {nominal:.3g}")
    assert l1 <= tol
    assert nominal > degrade
    # the metrics.json numbers agree with the recomputation
    assert (
        out.metrics["tracking"]["nominal"]["final_tracking_error"]
        > 3 * out.metrics["tracking"]["l1"]["final_tracking_error"]
    )
    if sid == "ch6-flocking-fixed":  # near the lattice: deviation energy second order, small
        assert (
            abs(
                _fixed_deviation_energy(ds, "q", "l1")
                - _fixed_deviation_energy(ds, "q_ideal", "l1")
            )
            < 0.002
        )


@pytest.mark.parametrize("sid", IDS)
def test_checks_pass_on_quick_variant(sid):
    checks = scenarios.get(sid).checks(outcome(sid))
    failed = [c for c in checks if not c[2]]
    assert checks and not failed, failed


@pytest.mark.parametrize("sid", IDS)
def test_dataset_variables_and_dims(sid):
    out = outcome(sid)
    ds = out.dataset
    trackers = ("l1", "nominal", "mrac") if sid in AFFINE else ("l1", "nominal")
    assert tuple(ds["tracker"].values) == trackers
    for var in ("q", "v", "q_ideal", "p_ideal", "u", "sigma_hat"):
        assert ds[var].dims == ("tracker", "time", "agent", "axis"), var
    for var in ("q", "v", "q_ideal", "p_ideal", "u"):
        assert np.all(np.isfinite(ds[var].values)), var
    assert np.all(np.isfinite(ds["sigma_hat"].sel(tracker="l1").values))
    for k in trackers[1:]:
        assert np.all(np.isnan(ds["sigma_hat"].sel(tracker=k).values))
    # the ideal network does not depend on the tracker
    for k in trackers[1:]:
        np.testing.assert_array_equal(
            ds["q_ideal"].sel(tracker=k).values, ds["q_ideal"].sel(tracker="l1").values
        )
    # the real agents start on their ideal agents
    np.testing.assert_array_equal(ds["q"].values[:, 0], ds["q_ideal"].values[:, 0])
    has_leader = sid in ("ch4-two-agent", "ch6-flocking-switching", "ch7-leader", "ch8-formation")
    assert ("q_leader" in ds) == has_leader and ("p_leader" in ds) == has_leader
    if sid not in AFFINE:
        assert out.metrics["mrac"].startswith("skipped")


@pytest.mark.scenario("ch7-consensus")
def test_ch7_ideal_consensus_reaches_moving_average():
    ds = outcome("ch7-consensus").dataset
    q, p = ds["q_ideal"].sel(tracker="l1").values, ds["p_ideal"].sel(tracker="l1").values
    t = ds["time"].values
    target = q[0].mean(axis=0) + t[-1] * p[0].mean(axis=0)
    spread0 = float(consensus_disagreement(q[0]))
    assert np.abs(q[-1] - target).max() < 0.02 * spread0
    np.testing.assert_allclose(
        p[-1], np.broadcast_to(p[0].mean(axis=0), p[-1].shape), atol=0.01 * np.abs(p[0]).max()
    )


@pytest.mark.scenario("ch8-formation")
def test_ch8_real_agents_keep_safety_radius_minus_tracking_bound():
    out = outcome("ch8-formation")
    ds = out.dataset
    spec = scenarios.get("ch8-formation").quick_spec()
    r_s, R = spec["safety_radius"], spec["detection_radius"]
    ideal_min = float(min_distance(ds["q_ideal"].sel(tracker="l1").values).min())
    assert r_s < ideal_min < R  # never closer than r_s, and the avoidance term acted
    for k in ds["tracker"].values:
        eps = float(ds["tracking_error"].sel(tracker=k).values.max())
        real_min = float(min_distance(ds["q"].sel(tracker=k).values).min())
        print(f"{k}: real min distance {real_min:.4f}, r_s - 2 eps = {r_s - 2 * eps:.4f}")
        assert real_min > r_s - 2 * eps
        assert real_min >= ideal_min - 2 * eps


@pytest.mark.scenario("ch6-flocking-fixed")
def test_fixed_flocking_deviation_energy_oracle_is_the_library_metric_when_lattice():
    # on the fixed grid edges (all shorter than r) the fixed-edge energy and the
    # proximity deviation energy of the initial snapshot count the same pairs
    ds = outcome("ch6-flocking-fixed").dataset
    q0 = ds["q_ideal"].sel(tracker="l1").values[0]
    e = _edges_fixed(ds)
    dist = np.linalg.norm(q0[e[:, 1]] - q0[e[:, 0]], axis=-1)
    mine = float(((dist - 7.0) ** 2).sum() / (len(e) + 1))
    assert mine == pytest.approx(float(deviation_energy(q0, 7.0, 8.4)), rel=1e-12)


@pytest.mark.scenario("ch8-formation")
def test_same_seed_same_run():
    spec = scenarios.get("ch8-formation").quick_spec()
    a = scenarios.run(spec, 3)
    b = scenarios.run(spec, 3)
    np.testing.assert_array_equal(a.dataset["q"].values, b.dataset["q"].values)
    assert a.metrics["sampled_parameters"] == b.metrics["sampled_parameters"]
    c = scenarios.run(spec, 4)
    assert not np.array_equal(a.dataset["q"].values, c.dataset["q"].values)


@pytest.mark.scenario("ch7-consensus")
def test_cli_runs_a_quick_framework_scenario(tmp_path, capsys):
    quick = scenarios.get("ch7-consensus").quick
    args = ["run", "ch7-consensus"]
    for k, v in quick.items():
        args += ["--set", f"{k}={v}"]
    code = main(args + ["--out", str(tmp_path)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    for rel in scenarios.get("ch7-consensus").outputs:
        assert (tmp_path / rel).is_file(), rel
    import xarray as xr

    with xr.open_dataset(tmp_path / "result.nc") as ds:
        assert ds["q"].dims == ("tracker", "time", "agent", "axis")
        assert list(ds["tracker"].values) == ["l1", "nominal", "mrac"]
        names = [
            k[len("metric_") :]
            for k in ds.data_vars
            if k.startswith("metric_") and not k.endswith("_ideal")
        ]
        assert "position_disagreement" in names
        series = {n: ds[f"metric_{n}"].values for n in names}
        ideal = {n: ds[f"metric_{n}_ideal"].values for n in names}
        assert all(ds[f"metric_{n}"].dims == ("tracker", "time") for n in names)
        # the stored series is the library metric of the stored trajectory
        np.testing.assert_allclose(
            series["position_disagreement"][0],
            consensus_disagreement(ds["q"].sel(tracker="l1").values),
            rtol=1e-12,
        )
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["status"] == "success"
    assert set(doc["metrics"]["tracking"]) == {"l1", "nominal", "mrac"}
    # metrics.json: final values only, equal to the last point of each stored series
    assert "series" not in doc["metrics"]
    for n in names:
        assert doc["metrics"]["coordination"]["l1"][n] == pytest.approx(series[n][0][-1])
        assert doc["metrics"]["coordination"]["ideal"][n] == pytest.approx(ideal[n][-1])
    assert (tmp_path / "metrics.json").stat().st_size < 20_000
    # the summary: the per-tracker tables, no line of more than a few numbers
    assert "  tracking:" in printed and "  coordination:" in printed
    assert max(len(line.split()) for line in printed.splitlines()) <= 12


def test_padding_states_of_smaller_agents_stay_zero():
    # a varying-gain agent (4 states) beside internal-dynamics agents (6 states): its two
    # padding states must keep zero derivatives, not inherit the previous agent's
    from l1coord.cooperative import Consensus
    from l1coord.framework import Framework, NominalTracker, simulate_framework
    from l1coord.graphs import cycle
    from l1coord.models.agents import VaryingGainAgent
    from l1coord.scenarios.framework_scenarios import make_agents

    values = scenarios.get("ch7-consensus").values
    agents = make_agents(dict(values), "affine", 4, None)
    rng = np.random.default_rng(1)
    fw = Framework(
        law=Consensus(),
        topology=cycle(4),
        agents=agents,
        tracker=NominalTracker(),
        q0=rng.normal(size=(4, 2)),
        p0=rng.normal(size=(4, 2)),
    )
    res = simulate_framework(fw, t_final=0.5, h=1e-3)
    vg = np.array([isinstance(a, VaryingGainAgent) for a in agents])
    assert vg.any() and (~vg).any()
    assert np.all(res.x[:, vg, 4:] == 0.0)
    assert np.any(res.x[:, ~vg, 4:] != 0.0)
