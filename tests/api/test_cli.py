"""The l1coord command: list, run, outputs and one-line errors."""

import json
import os
import subprocess
import sys

import pytest
import xarray as xr

from l1coord.cli import main

SHORT = ["--set", "t_final=0.5", "--set", "T_s=1e-4"]


def test_list_prints_ids_titles_and_what_they_reproduce(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "ch2-mimo" in out and "2.4.1" in out and "non-affine MIMO" in out


def test_run_writes_declared_outputs(tmp_path, capsys):
    out = tmp_path / "ch2"
    assert main(["run", "ch2-mimo", *SHORT, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "success" in printed and "compile" in printed
    ds = xr.open_dataset(out / "result.nc")
    try:
        for var in ("y", "r", "y_des", "u", "x", "sigma_hat"):
            assert var in ds and ds[var].dims[0] == "time"
        assert ds["time"].attrs["units"] == "s"
        assert ds.sizes["time"] == 0.5 / 1e-4 / 10 + 1
    finally:
        ds.close()
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "success" and doc["seed"] is None
    assert doc["spec"]["parameters"]["T_s"] == 1e-4
    assert {"compile_s", "simulate_s"} <= set(doc["timing"])
    assert {"numpy", "numba", "l1coord"} <= set(doc["versions"])
    for name in ("fig_2_4_1_outputs.png", "fig_2_4_2_internal_states.png",
                 "fig_2_4_3_controls.png"):
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    leftovers = [p for p in out.rglob("*") if p.name.endswith(".part")]
    assert not leftovers


def test_config_file_and_seed(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("seed = 3\n[params]\nt_final = 0.2\nT_s = 1e-4\n")
    out = tmp_path / "o"
    assert main(["run", "ch2-mimo", "--config", str(cfg), "--out", str(out), "--quiet",
                 "--no-figures"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["seed"] == 3 and doc["spec"]["parameters"]["t_final"] == 0.2
    assert doc["metrics"]["sampled_parameters"]["c1"] != 5.0


@pytest.mark.parametrize("argv,pattern", [
    (["run", "ch2-mimoo"], "unknown scenario 'ch2-mimoo'; did you mean 'ch2-mimo'"),
    (["run", "ch2-mimo", "--set", "T_S=1e-4"], "no parameter 'T_S'; did you mean 'T_s'"),
    (["run", "ch2-mimo", "--set", "k=fast"], "argument 'k': expected a value of type float"),
    (["run", "ch2-mimo", "--set", "k=-1"], "argument 'k': expected a positive number"),
    (["run", "ch2-mimo", "--set", "reference=sinus"], "argument 'reference'"),
    (["run", "ch2-mimo", "--set", "T_s=1e-4", "--set", "h=3e-5"], "integer multiple"),
    (["run", "ch2-mimo", "--set", "a_m=1"], "argument 'A_m': expected a Hurwitz matrix"),
    (["run", "ch2-mimo", "--set", "kequals"], "expected key=value"),
])
def test_user_errors_give_one_line_and_nonzero_exit(argv, pattern, capsys, tmp_path):
    code = main(argv + ["--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code != 0
    assert pattern in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_config_file_names_file_key_and_reason(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("kk = 3\n")
    assert main(["run", "ch2-mimo", "--config", str(cfg)]) != 0
    err = capsys.readouterr().err
    assert "bad.toml" in err and "'kk'" in err and "did you mean 'k'" in err
    cfg.write_text("k = [\n")
    assert main(["run", "ch2-mimo", "--config", str(cfg)]) != 0
    assert "not valid TOML" in capsys.readouterr().err


def test_unwritable_output_directory(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", "ch2-mimo", *SHORT, "--out", str(blocker / "sub")]) != 0
    err = capsys.readouterr().err
    assert "cannot create the output directory" in err and "Traceback" not in err


def test_divergence_exits_nonzero_with_where_and_when(tmp_path, capsys):
    # a wrong-signed predictor input gain destabilises the loop
    out = tmp_path / "div"
    code = main(["run", "ch2-mimo", "--set", "b_m=-1,5", "--set", "t_final=2",
                 "--set", "T_s=1e-4", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "diverged at t =" in err and "x[" in err
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "diverged"


def test_console_script_runs_in_a_subprocess(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "l1coord.cli", "run", "nope"],
                          capture_output=True, text=True, env=dict(os.environ), timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("l1coord: error: unknown scenario 'nope'")
