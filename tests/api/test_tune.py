"""l1coord tune: a tiny study writes its outputs and resumes; bad input is one line."""

import csv
import math

import pytest

from l1coord import scenarios
from l1coord.cli import load_config, main
from l1coord.errors import ConfigError
from l1coord.tune import tune  # noqa: E402

FIXED = {"t_final": "1.0", "transient": "0.5"}
PARAMS = ["k=20:320:log", "T_s=1e-4:1e-3:log"]


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune")
    first = tune(
        "ch2-mimo",
        PARAMS,
        out,
        n_trials=2,
        seeds=2,
        fixed=FIXED,
        constraints=["delay_margin>=0.001"],
        executor="serial",
    )
    rows_first = _rows(out / "trials.csv")
    second = tune(
        "ch2-mimo",
        PARAMS,
        out,
        n_trials=3,
        seeds=2,
        fixed=FIXED,
        constraints=["delay_margin>=0.001"],
        executor="serial",
    )
    return out, first, rows_first, second


def test_rerun_resumes_the_study(study):
    out, first, rows_first, second = study
    assert first.n_trials == 2 and second.n_trials == 3
    rows = _rows(out / "trials.csv")
    assert len(rows) == 3
    for a, b in zip(rows_first, rows[:2]):  # the stored trials are kept, not rerun
        assert a == b


def test_best_is_the_feasible_minimum_and_runs_from_its_toml(study):
    out, _, _, second = study
    rows = [r for r in _rows(out / "trials.csv") if r["state"] == "COMPLETE"]
    feasible = [r for r in rows if float(r["delay_margin"]) >= 0.001]
    assert {r["feasible"] for r in feasible} == {"True"}
    best = min(feasible, key=lambda r: float(r["objective"]))
    assert second.best["objective"] == pytest.approx(float(best["objective"]))
    cfg = load_config(out / "best.toml")
    assert set(cfg) == {"k", "T_s", "t_final", "transient"}
    spec = scenarios.make("ch2-mimo", **cfg)  # what 'l1coord run --config' does
    assert spec["k"] == pytest.approx(float(best["k"]))
    n = spec["t_final"] / spec["T_s"]  # T_s snapped to a whole number of steps
    assert abs(n - round(n)) < 1e-6
    assert 20 <= spec["k"] <= 320
    assert (out / "pareto.png").stat().st_size > 0 and (out / "study.db").is_file()
    assert second.default["delay_margin"] > 0 and math.isfinite(second.ratio())


def test_a_constraint_no_trial_meets_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="no trial of 1 satisfies delay_margin>=0.039"):
        tune(
            "ch2-mimo",
            PARAMS,
            tmp_path,
            n_trials=1,
            seeds=0,
            fixed=FIXED,
            constraints=["delay_margin>=0.039"],
            executor="serial",
        )


def test_another_search_in_the_same_directory_is_refused(study):
    out = study[0]
    with pytest.raises(ConfigError, match="another search"):
        tune(
            "ch2-mimo",
            ["k=20:80"],
            out,
            n_trials=4,
            seeds=2,
            fixed=FIXED,
            constraints=["delay_margin>=0.001"],
            executor="serial",
        )


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--param", "kk=1:2"], "no parameter 'kk'"),
        (["--param", "k=80:20"], "low < high"),
        (["--param", "k=0:20:log"], "low > 0"),
        (["--param", "k=a:b"], "numbers"),
        (["--param", "reference=1:2"], "numeric parameters only"),
        (["--param", "k=20:80", "--constraint", "delay_margin>=0.5"], "cannot be satisfied"),
        (["--param", "k=20:80", "--constraint", "overshoot<=3"], "expected delay_margin"),
        # what an unquoted --constraint delay_margin>=default leaves after the shell
        (["--param", "k=20:80", "--constraint", "delay_margin"], "quote it"),
    ],
)
def test_bad_input_is_one_line(args, needle, tmp_path, capsys):
    code = main(["tune", "ch2-mimo", "--out", str(tmp_path), "--executor", "serial", *args])
    err = capsys.readouterr().err
    assert code != 0
    assert err.count("\n") == 1 and err.startswith("l1coord: error:") and needle in err


def test_l1_condition_of_the_chapter2_design():
    from l1coord.tune import _l1_condition

    assert _l1_condition(scenarios.make("ch2-mimo"))
    # a predictor input gain of the wrong sign breaks -(df/du) B_m^-1 W > 0
    assert not _l1_condition(scenarios.make("ch2-mimo", b_m=(-1.0, 5.0)))


def test_l1_condition_is_checked_once_per_plant_and_filter(monkeypatch):
    import l1coord.tune as tune

    monkeypatch.setattr(tune, "_CH2_CONDITION", {})
    assert tune._l1_condition(scenarios.make("ch2-mimo"))
    # k, T_s and A_m do not enter -(df/du) B_m^-1 W: the check is not repeated
    assert tune._l1_condition(scenarios.make("ch2-mimo", k=160.0, a_m=-60.0, T_s=5e-5))
    assert len(tune._CH2_CONDITION) == 1
    # a plant coefficient does: c1 = -5 turns the sign of df1/du1 on the box
    assert not tune._l1_condition(scenarios.make("ch2-mimo", c1=-5.0))
    assert len(tune._CH2_CONDITION) == 2
