"""Grid expansion, seeding, the TOML and CLI front ends, and resuming an interrupted sweep."""

import json
import signal
import subprocess

import numpy as np
import pytest
import xarray as xr
from _sweep_helpers import ROOT, SHORT, assert_same_results, cli, env, stop, wait_for

from l1coord import cli as l1cli
from l1coord import scenarios
from l1coord.errors import ConfigError, UnknownNameError, ValidationError
from l1coord.sweeps import SweepSpec, load_sweep_config, point_key, run_sweep, sweep_seeds


def test_grid_expands_to_the_cartesian_product_first_axis_slowest():
    sw = SweepSpec(
        "ch2-mimo",
        grid={"T_s": ["1e-3", 1e-4], "k": [20, 40, 80]},
        seeds=2,
        params={"t_final": "0.5"},
    )
    pts = sw.points()
    assert len(pts) == 6 and sw.n_runs() == 12
    assert [p.index for p in pts[:4]] == [(0, 0), (0, 1), (0, 2), (1, 0)]
    assert dict(pts[1].values) == {"T_s": 1e-3, "k": 40.0}
    spec = sw.scenario_spec(pts[5])
    assert (spec["T_s"], spec["k"], spec["t_final"]) == (1e-4, 80.0, 0.5)
    assert sw.axes() == {"T_s": [1e-3, 1e-4], "k": [20.0, 40.0, 80.0]}


def test_tuple_parameters_on_the_grid_and_bad_grids_are_refused():
    sw = SweepSpec("ch2-mimo", grid={"b_m": ["1,5", "-1,5"]}, nominal=True)
    assert [p.values["b_m"] for p in sw.points()] == [(1.0, 5.0), (-1.0, 5.0)]
    assert sw.axes()["b_m"] == ["1.0,5.0", "-1.0,5.0"]
    with pytest.raises(UnknownNameError, match="did you mean 'T_s'"):
        SweepSpec("ch2-mimo", grid={"Ts": [1e-3]})
    with pytest.raises(ValidationError, match="distinct"):
        SweepSpec("ch2-mimo", grid={"k": [20, 20.0]})
    with pytest.raises(ValidationError, match="not also on the grid"):
        SweepSpec("ch2-mimo", grid={"k": [20]}, params={"k": 40})
    with pytest.raises(ValidationError, match="c1 is uncertain"):
        SweepSpec("ch2-mimo", grid={"c1": [4, 6]}, seeds=3)
    assert len(SweepSpec("ch2-mimo", grid={"c1": [4, 6]}, seeds=3, nominal=True).points()) == 2


def test_seeds_are_reproducible_independent_and_extendable():
    a = sweep_seeds(6, base_seed=7)
    assert a == sweep_seeds(6, base_seed=7)
    assert sweep_seeds(3, base_seed=7) == a[:3]
    assert len(set(a)) == 6 and all(0 <= s < 2**63 for s in a)
    assert set(sweep_seeds(6, base_seed=8)).isdisjoint(a)
    assert SweepSpec("ch2-mimo", seeds=0).seed_list() == [None]
    assert SweepSpec("ch2-mimo", seeds=4, nominal=True).seed_list() == [None]
    np.testing.assert_array_equal(
        SweepSpec("ch2-mimo", seeds=2, base_seed=7).seed_coordinate(), a[:2]
    )


def test_point_key_changes_with_any_value_and_the_seed():
    v = dict(scenarios.make("ch2-mimo").values)
    k0 = point_key("ch2-mimo", v, 1)
    assert k0 == point_key("ch2-mimo", dict(v), 1)
    assert k0 != point_key("ch2-mimo", v, 2)
    assert k0 != point_key("ch2-mimo", v, None)
    assert k0 != point_key("ch2-mimo", {**v, "k": 80.00000000000001}, 1)


def test_each_stored_run_equals_the_scenario_run_with_its_seed(tmp_path):
    sw = SweepSpec("ch2-mimo", grid={"k": [40, 80]}, seeds=2, base_seed=3, params=SHORT)
    ds = run_sweep(sw, tmp_path, executor="serial").dataset
    seed = int(ds.seed.values[1])
    out = scenarios.run(scenarios.make("ch2-mimo", k=80, **SHORT), seed)
    got = ds.sel(k=80.0, seed=seed)
    np.testing.assert_array_equal(
        got["max_abs_y_minus_y_des_after_transient"].values,
        out.metrics["max_abs_y_minus_y_des_after_transient"],
    )
    assert float(got["sampled_parameters.c1"]) == out.metrics["sampled_parameters"]["c1"]
    assert float(got["x3_range_min"]) == out.metrics["x3_range"][0]
    assert ds["status"].dims == ("k", "seed")
    assert ds["peak_abs_u"].dims == ("k", "seed", "channel")
    reread = xr.open_dataset(tmp_path / "sweep.nc")
    assert_same_results(reread.load(), ds)
    reread.close()


def test_toml_config_and_cli_overrides(tmp_path, capsys):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        'scenario = "ch2-mimo"\nseeds = 1\n[grid]\nk = [40, 80]\n'
        "[params]\nt_final = 0.5\nT_s = 1e-3\n"
    )
    assert load_sweep_config(cfg)["grid"] == {"k": [40, 80]}
    rc = l1cli.main(
        [
            "sweep",
            "--config",
            str(cfg),
            "--set",
            "T_s=1e-4",
            "--executor",
            "serial",
            "--out",
            str(tmp_path / "out"),
            "--quiet",
        ]
    )
    assert rc == 0
    ds = xr.open_dataset(tmp_path / "out" / "sweep.nc")
    assert list(ds.k.values) == [40.0, 80.0] and ds.sizes["seed"] == 1
    assert json.loads(ds.attrs["sweep"])["params"] == {"t_final": 0.5, "T_s": 1e-4}
    ds.close()
    bad = tmp_path / "bad.toml"
    bad.write_text('scenario = "ch2-mimo"\nsede = 3\n')
    with pytest.raises(ConfigError, match="unknown key 'sede'; did you mean 'seeds'"):
        load_sweep_config(bad)


def test_cli_user_errors_are_one_line(tmp_path, capsys):
    assert l1cli.main(["sweep", "ch2-mimo", "--grid", "kk=1,2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean 'k'" in err
    assert l1cli.main(["sweep", "ch2-mimo", "--grid", "k=1,,2", "--out", str(tmp_path)]) == 2
    assert "--grid k" in capsys.readouterr().err
    assert (
        l1cli.main(
            [
                "sweep",
                "ch2-mimo",
                "--format",
                "zarr",
                "--executor",
                "serial",
                "--out",
                str(tmp_path / "z"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "pip install zarr" in err and err.count("\n") == 1
    assert not (tmp_path / "z" / "points").exists()  # refused before any run
    assert (
        l1cli.main(
            [
                "sweep",
                "ch2-mimo",
                "--executor",
                "serial",
                "--scheduler",
                "tcp://127.0.0.1:1",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "scheduler" in capsys.readouterr().err


@pytest.mark.slow
def test_a_killed_sweep_resumes_to_the_uninterrupted_result(tmp_path):
    args = [
        "--grid",
        "k=40,80",
        "--grid",
        "a_m=-100,-50",
        "--seeds",
        "4",
        "--set",
        "t_final=1.0",
        "--set",
        "T_s=1e-4",
        "--executor",
        "serial",
        "--batch-size",
        "1",
        "--quiet",
    ]
    sw = SweepSpec(
        "ch2-mimo",
        grid={"k": [40, 80], "a_m": [-100, -50]},
        seeds=4,
        params={"t_final": 1.0, "T_s": 1e-4},
    )
    full = run_sweep(sw, tmp_path / "full", executor="serial", batch_size=1).dataset
    out = tmp_path / "killed"
    points = out / "points"
    proc = subprocess.Popen(
        cli("sweep", "ch2-mimo", *args, "--out", str(out)),
        cwd=ROOT,
        env=env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(
            lambda: points.is_dir() and len(list(points.glob("*.json"))) >= 2,
            60,
            "the first stored runs",
        )
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        stop(proc)
    stored = len(list(points.glob("*.json")))
    assert 2 <= stored < 16 and not (out / "sweep.nc").exists()
    res = run_sweep(sw, out, executor="serial", batch_size=1)
    assert res.n_skipped == stored and res.n_runs == 16
    assert len(list(points.glob("*.json"))) == 16
    assert_same_results(res.dataset, full)
    again = run_sweep(sw, out, executor="serial")
    assert again.n_skipped == 16 and again.n_tasks == 0
    assert_same_results(again.dataset, full)


def test_an_interrupted_sweep_keeps_its_finished_runs(tmp_path, monkeypatch):
    from l1coord.sweeps import execute

    sw = SweepSpec("ch2-mimo", grid={"k": [40, 80, 160]}, seeds=2, params=SHORT)
    full = run_sweep(sw, tmp_path / "full", executor="serial", batch_size=2).dataset
    real = execute.run_task
    calls = []

    def flaky(task):
        calls.append(task)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(execute, "run_task", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sw, tmp_path / "cut", executor="serial", batch_size=2)
    assert len(list((tmp_path / "cut" / "points").glob("*.json"))) == 2
    monkeypatch.setattr(execute, "run_task", real)
    res = run_sweep(sw, tmp_path / "cut", executor="serial", batch_size=2)
    assert res.n_skipped == 2 and res.n_tasks == 2
    assert_same_results(res.dataset, full)
