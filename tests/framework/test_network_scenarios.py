"""Network settings of the framework scenarios and the two network studies (quick)."""

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.cli import main
from l1coord.scenarios.framework_params import network_models, network_params

FRAMEWORK = (
    "ch4-two-agent",
    "ch6-flocking-fixed",
    "ch6-flocking-switching",
    "ch7-consensus",
    "ch7-leader",
    "ch8-formation",
)
STUDIES = ("ch7-consensus-network", "ch6-flocking-network")

pytestmark = pytest.mark.scenario  # each scenario's tests share a worker with its others


@pytest.mark.parametrize("sid", FRAMEWORK + STUDIES)
def test_every_framework_scenario_declares_the_network_settings(sid):
    spec = scenarios.get(sid)
    assert set(network_params()) <= set(spec.params)


@pytest.mark.parametrize("sid", FRAMEWORK)
def test_the_defaults_build_the_perfect_framework(sid):
    # None for each part: the Framework is built as without a network, and the loop binds
    # the perfect network's identity kernels (test_network: bit for bit)
    models = network_models(dict(scenarios.get(sid).values))
    assert models == {"comm": None, "sensors": None, "actuators": None, "exchange": "ideal"}


@pytest.mark.parametrize(
    ("setting", "name"),
    [("tau=-0.1", "tau"), ("p_loss=1.5", "p_loss"), ("T_c=0.0015", "T_c"), ("tau=100", "tau")],
)
def test_bad_network_settings_are_one_line_cli_errors(setting, name, tmp_path, capsys):
    code = main(
        ["run", "ch7-consensus", "--set", "n_agents=4", "--set", "t_final=1", "--set",
         "T_s=1e-3", "--set", setting, "--out", str(tmp_path / "out"), "--no-figures",
         "--quiet"]
    )  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code != 0
    assert f"'{name}'" in err and "\n" not in err


_CACHE: dict = {}


def outcome(sid):
    if sid not in _CACHE:
        _CACHE[sid] = scenarios.run(scenarios.get(sid).quick_spec(), None)
    return _CACHE[sid]


@pytest.mark.parametrize("sid", STUDIES)
def test_network_study_runs_and_its_checks_pass(sid):
    out = outcome(sid)
    spec = scenarios.get(sid)
    assert out.status == "success"
    for desc, measured, passed in spec.checks(out):
        assert passed, (desc, measured)
    ds = out.dataset
    err = out.metrics["coordination_error_vs_perfect_network"]
    for tracker in out.metrics["trackers"]:
        # recomputed from the dataset: max_i ||q_i - q_i^perfect|| at the final time
        q = ds["q"].sel(tracker=tracker).values
        e = np.linalg.norm(q - ds["q_perfect"].values, axis=-1).max(axis=-1)
        assert err[tracker]["final"] == pytest.approx(e[-1], rel=1e-12)
        net = out.metrics["tracking"][tracker]["network"]
        assert net["mean_age_of_information"] >= spec.values["tau"]
        assert 0 < net["delivery_ratio"] < 1
    # the ideal network is the same under every tracker (it reads no real state)
    qi = ds["q_ideal"].values
    np.testing.assert_array_equal(qi[0], qi[1])
