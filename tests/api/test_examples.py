"""The examples run (small) and do what they say."""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ch2_quickstart():
    metrics = _load("ch2_quickstart").main(3.0)
    assert max(metrics["max_abs_y_minus_r_after_transient"]) < 0.01


def test_user_plant_tracks_desired_system():
    # an independent bound: the L1 error with k = 60 stays well below the reference amplitude
    assert _load("user_plant").main(2.0) < 0.05


def test_user_agents_example_l1_tracks_better_than_nominal():
    errors = _load("user_agents").main(4.0)
    # the user's agents differ from the stated nominal model (drag, input non-linearity):
    # the L1 tracker removes most of the deviation the nominal tracker leaves
    assert errors["l1"] < 0.5 * errors["nominal"]


def test_user_law_example_aligns_and_tracks():
    out = _load("user_law").main(6.0)
    # Cucker-Smale with beta < 1/2 aligns the ideal velocities (Cucker and Smale 2007)
    assert out["velocity_spread_end"] < 0.2 * out["velocity_spread_start"]
    # the L1 tracker keeps the real agents (a drag it does not know) near their ideal ones
    assert out["max_tracking_error"] < 0.1


def test_zenoh_agent_example_joins_a_lockstep_run():
    import pytest

    pytest.importorskip("zenoh")
    diff = _load("zenoh_agent").main(0.05)
    # a pure-Python ideal agent in the run: the engine's agents and its own ideal states
    # are the in-process framework's (the same law, model and step, to rounding)
    assert diff["engine_agents"] <= 1e-9 and diff["python_agent"] <= 1e-9
