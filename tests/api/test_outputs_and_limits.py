"""Output directories that are complete or clearly not, runs sized before allocation,
configuration files and stored sweep points with one-line errors."""

import dataclasses
import json
import os
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import xarray as xr

from l1coord import scenarios
from l1coord._budget import MemoryBudgetError, parse_size
from l1coord.cli import main
from l1coord.errors import ConfigError, UnknownNameError, did_you_mean
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Ch2MimoPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate, simulate_batch

SHORT = ["--set", "t_final=0.2", "--set", "T_s=1e-4"]
CTRL = dict(A_m=-100 * np.eye(2), B_m=np.diag([1.0, 5.0]), W=-np.eye(2), k=80.0, T_s=1e-4)


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err[:2000]
    assert "Traceback" not in err
    return lines[0]


def _consistent(out) -> bool:
    """metrics.json describes the result.nc beside it (the horizon gives the samples)."""
    doc = json.loads((out / "metrics.json").read_text())
    par = doc["spec"]["parameters"]
    with xr.open_dataset(out / "result.nc") as ds:
        n_time = ds.sizes["time"]
    return n_time == round(par["t_final"] / par["T_s"] / par["record_every"]) + 1


# ------------------------------------------------------------------ divergence messages
def test_divergence_message_prints_plain_numbers():
    ctrl = L1OutputFeedback(**{**CTRL, "B_m": np.diag([-1.0, 5.0])})
    res = simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=2.0, throw=False)
    assert res.status.value == "diverged"
    m = re.search(r"x\[\d\] = (\S+) exceeds the bound (\S+)$", res.message)
    assert m is not None, res.message
    assert "np." not in res.message
    value = float(m.group(1))  # a plain number, not np.float64(...)
    assert not abs(value) <= float(m.group(2))


def test_framework_divergence_message_prints_plain_numbers():
    from l1coord.cooperative import Consensus
    from l1coord.framework import Framework, L1Tracker, simulate_framework
    from l1coord.graphs import cycle
    from l1coord.models.agents import NonAffineAgent

    n = 4
    rng = np.random.default_rng(0)
    q0, p0 = rng.normal(size=(n, 2)) * 3.0, rng.normal(size=(n, 2))
    fw = Framework(
        law=Consensus(),
        topology=cycle(n),
        agents=[NonAffineAgent()] * n,
        tracker=L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3),
        q0=q0,
        p0=p0,
        x0=np.column_stack([q0, p0 * 1e7, np.zeros((n, 2))]),
    )
    res = simulate_framework(fw, t_final=0.1, h=1e-3, throw=False)
    m = re.search(r"state x\[\d\] = (\S+) exceeds the bound", res.message)
    assert res.status == "diverged" and m is not None, res.message
    assert "np." not in res.message
    assert not abs(float(m.group(1))) <= 1e6


# ------------------------------------------------------------------ size before allocation
def test_huge_recording_refused_in_one_line_by_the_command(tmp_path):
    out = tmp_path / "runs" / "big"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "l1coord.cli",
            "run",
            "ch2-mimo",
            "--set",
            "t_final=1e6",
            "--set",
            "record_every=1",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode != 0
    line = _one_line(proc.stderr)
    assert line.startswith("l1coord: error:") and "record_every" in line
    assert "memory" in line
    assert not (tmp_path / "runs").exists()  # refused before anything was written


@pytest.mark.parametrize("setting", ["t_final=1e300", "T_s=1e-300"])
def test_absurd_step_counts_refused_in_one_line(tmp_path, capsys, setting):
    out = tmp_path / "a" / "b"
    assert main(["run", "ch2-mimo", "--set", setting, "--out", str(out)]) != 0
    line = _one_line(capsys.readouterr().err)
    assert "steps" in line and "t_final" in line
    assert "Maximum allowed dimension" not in line
    assert not (tmp_path / "a").exists()


def test_max_memory_option_and_keyword_agree_with_the_recorded_arrays():
    plant, ctrl, ref = Ch2MimoPlant(), L1OutputFeedback(**CTRL), Sinusoid()
    res = simulate(plant, ctrl, ref, t_final=0.05, record_every=5)
    # bytes of everything recorded: time, the plant's x, y, u, r and the controller state
    widths = sum(res[s].shape[1] for s in ("x", "y", "u", "r")) + ctrl.n_state
    need = 8 * res.time.size * (1 + widths)
    simulate(plant, ctrl, ref, t_final=0.05, record_every=5, max_memory=need)
    with pytest.raises(MemoryBudgetError, match="record_every"):
        simulate(plant, ctrl, ref, t_final=0.05, record_every=5, max_memory=need - 1)
    with pytest.raises(MemoryBudgetError, match="for 3 runs"):
        simulate_batch(
            [(plant, ctrl, ref)] * 3, t_final=0.05, record_every=5, max_memory=3 * need - 1
        )


def test_max_memory_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "ch2-mimo", *SHORT, "--max-memory", "10K", "--out", str(out)]) != 0
    line = _one_line(capsys.readouterr().err)
    assert "10 KiB" in line and "--max-memory" in line and "record_every" in line
    assert not out.exists()
    assert "L1COORD_MAX_MEMORY" not in os.environ  # restored after the command


def test_ideal_network_and_framework_sized_before_allocation():
    from l1coord.cooperative import Consensus, simulate_ideal
    from l1coord.framework import Framework, L1Tracker, simulate_framework
    from l1coord.graphs import cycle
    from l1coord.models.agents import NonAffineAgent

    q0, p0 = np.zeros((3, 2)), np.ones((3, 2))
    with pytest.raises(MemoryBudgetError, match="ideal-network run"):
        simulate_ideal(Consensus(1.0), q0, p0, topology=cycle(3), t_final=1e6, h=1e-3)
    with pytest.raises(MemoryBudgetError, match="steps"):
        simulate_ideal(Consensus(1.0), q0, p0, topology=cycle(3), t_final=1e300, h=1e-3)
    fw = Framework(
        law=Consensus(),
        topology=cycle(3),
        agents=[NonAffineAgent()] * 3,
        tracker=L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3),
        q0=q0,
        p0=p0,
    )
    with pytest.raises(MemoryBudgetError, match="framework run"):
        simulate_framework(fw, t_final=1.0, h=1e-3, max_memory="1K")


@pytest.mark.parametrize(
    "text,nbytes",
    [
        ("2G", 2 * 2**30),
        ("500M", 500 * 2**20),
        ("1.5GiB", 3 * 2**29),
        ("2e9", 2 * 10**9),
        (4096, 4096),
        ("3 kB", 3000),
    ],
)
def test_parse_size(text, nbytes):
    assert parse_size("max_memory", text) == nbytes


@pytest.mark.parametrize("bad", ["", "lots", "-1G", "0", "1Q", True])
def test_parse_size_refuses(bad):
    with pytest.raises((ValueError, TypeError), match="max_memory"):
        parse_size("max_memory", bad)


# ------------------------------------------------------------------ output directories
@pytest.fixture(scope="module")
def two_outcomes():
    """Outcomes of two different horizons (0.2 s and 0.3 s)."""
    a = scenarios.run(scenarios.make("ch2-mimo", t_final=0.2, T_s=1e-4))
    b = scenarios.run(scenarios.make("ch2-mimo", t_final=0.3, T_s=1e-4))
    return a, b


def _interrupting(outcome):
    def boom(_outcome, _figures_dir):
        raise KeyboardInterrupt

    return dataclasses.replace(outcome, spec=dataclasses.replace(outcome.spec, plotter=boom))


def test_interrupted_second_run_keeps_the_finished_one_whole(tmp_path, two_outcomes):
    old, new = two_outcomes
    out = tmp_path / "run"
    scenarios.write_outputs(old, out, figures=False)
    with pytest.raises(KeyboardInterrupt):
        scenarios.write_outputs(_interrupting(new), out)  # stops while drawing the figures
    assert (out / "metrics.json").exists() and _consistent(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging left


@pytest.mark.parametrize("stop_at", range(1, 8))  # every file move of the write
def test_interruption_while_moving_into_place_never_mixes_runs(
    tmp_path, two_outcomes, monkeypatch, stop_at
):
    import l1coord._outdir as outdir

    old, new = two_outcomes
    out = tmp_path / "run"
    scenarios.write_outputs(old, out)
    calls = {"n": 0}
    real = os.replace

    def flaky(src, dst):
        calls["n"] += 1
        if calls["n"] == stop_at:
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(outdir.os, "replace", flaky)
    with pytest.raises(KeyboardInterrupt):
        scenarios.write_outputs(new, out, figures=False)
    monkeypatch.undo()
    # complete (one run's metrics.json and result.nc) or clearly not (no metrics.json)
    if (out / "metrics.json").exists():
        assert _consistent(out)
        doc = json.loads((out / "metrics.json").read_text())
        if doc["spec"]["parameters"]["t_final"] == 0.3:  # the new run: no old figures beside
            assert not (out / "figures").exists()
    assert not list(tmp_path.glob("*.part"))


def test_leftover_part_files_of_a_killed_run_are_removed(tmp_path, two_outcomes):
    old, _ = two_outcomes
    out = tmp_path / "run"
    (out / "figures").mkdir(parents=True)
    stale = [out / ".result.nc.x1y2.part", out / "figures" / ".fig.png.abc.part"]
    for p in stale:
        p.write_text("half")
    (tmp_path / ".run.k3j4.part").mkdir()
    (tmp_path / ".run.k3j4.part" / "result.nc").write_text("half")
    (out / "notes.txt").write_text("mine")  # not the run's: kept
    scenarios.write_outputs(old, out, figures=False)
    assert not any(p.exists() for p in stale)
    assert not (tmp_path / ".run.k3j4.part").exists()
    assert (out / "notes.txt").read_text() == "mine" and _consistent(out)


_HOLD = textwrap.dedent("""
    import sys, time
    from l1coord._outdir import locked_output_dir
    with locked_output_dir(sys.argv[1]):
        print("held", flush=True)
        time.sleep(120)
""")


@pytest.fixture
def held(tmp_path):
    """A directory whose lock another process holds (a run in progress)."""
    out = tmp_path / "busy"
    proc = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "held"
        yield out
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stdout.close()


def test_concurrent_run_into_the_same_directory_is_refused(held, capsys):
    t0 = time.perf_counter()
    assert main(["run", "ch2-mimo", *SHORT, "--no-figures", "--out", str(held)]) != 0
    line = _one_line(capsys.readouterr().err)
    assert "in use by another l1coord run" in line and str(held) in line
    assert not held.exists()  # nothing written beside the other run
    assert time.perf_counter() - t0 < 60  # refused up front, not after running


def test_concurrent_sweep_into_the_same_directory_is_refused(held):
    from l1coord._outdir import OutputBusyError
    from l1coord.sweeps import SweepSpec, run_sweep

    sweep = SweepSpec(scenario="ch2-mimo", grid={"k": [80.0]}, params=dict(t_final=0.05))
    with pytest.raises(OutputBusyError, match="in use"):
        run_sweep(sweep, held, executor="serial")


def test_concurrent_report_into_the_same_directory_is_refused(held, tmp_path, capsys):
    assert main(["reproduce", "--quick", "--only", "ch2-mimo", "--quiet", "--out", str(held)]) != 0
    assert "in use by another l1coord run" in _one_line(capsys.readouterr().err)
    assert not held.exists()
    assert main(["reproduce", "--only", "no-such-*", "--out", str(tmp_path / "r")]) != 0
    capsys.readouterr()
    assert not (tmp_path / "r").exists()  # refused before anything was written


def test_refused_run_leaves_no_directory(tmp_path, capsys):
    out = tmp_path / "deep" / "er"
    assert main(["run", "ch2-mimo", "--set", "t_final=1e300", "--out", str(out)]) != 0
    assert main(["run", "ch2-mimo", "--set", "k=-1", "--out", str(out)]) != 0
    capsys.readouterr()
    assert list(tmp_path.iterdir()) == []


def test_interrupted_sweep_removes_the_old_result_first(tmp_path, monkeypatch):
    from l1coord.sweeps import SweepSpec, execute, run_sweep

    out = tmp_path / "sw"
    params = dict(t_final=0.05, T_s=1e-4)
    run_sweep(
        SweepSpec(scenario="ch2-mimo", grid={"k": [80.0]}, params=params),
        out,
        executor="serial",
        study=False,
    )
    assert (out / "sweep.nc").exists()

    def interrupted(task):
        raise KeyboardInterrupt

    monkeypatch.setattr(execute, "run_task", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(
            SweepSpec(scenario="ch2-mimo", grid={"k": [60.0]}, params=params),
            out,
            executor="serial",
            study=False,
        )
    # the old sweep.nc would describe another grid than sweep.json: it must be gone
    assert not (out / "sweep.nc").exists()
    assert json.loads((out / "sweep.json").read_text())["grid"]["k"] == [60.0]


# ------------------------------------------------------------------ configuration files
@pytest.mark.parametrize(
    "content,pattern",
    [
        (b'k = "\xff\xfe"\n', r"not UTF-8 .*line 1"),
        (b"params = 3\n", r"key 'params': expected a table"),
        (b"params = [1, 2]\n", r"key 'params': expected a table"),
        (b'params = "k=1"\n', r"key 'params': expected a table"),
        (b"[params.k]\nx = 1\n", r"key 'params.k': expected a value, got a table"),
        (b"[k]\nx = 1\n", r"key 'k': unexpected table"),
    ],
)
def test_bad_run_config_files_give_one_line(tmp_path, capsys, content, pattern):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(content)
    assert main(["run", "ch2-mimo", "--config", str(cfg), "--out", str(tmp_path / "o")]) != 0
    line = _one_line(capsys.readouterr().err)
    assert re.search(pattern, line) and str(cfg) in line, line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "content,pattern",
    [
        (b'scenario = "ch2-mimo"\n# \xe9\n', r"not UTF-8 .*line 2"),
        (b'scenario = "ch2-mimo"\ngrid = 3\n', r"key 'grid': expected a table"),
        (b'scenario = "ch2-mimo"\nparams = [1]\n', r"key 'params': expected a table"),
        (b'scenario = "ch2-mimo"\n[grid.k]\nx = 1\n', r"key 'grid.k': expected a value"),
    ],
)
def test_bad_sweep_config_files_give_one_line(tmp_path, capsys, content, pattern):
    cfg = tmp_path / "s.toml"
    cfg.write_bytes(content)
    assert main(["sweep", "--config", str(cfg), "--out", str(tmp_path / "o")]) != 0
    line = _one_line(capsys.readouterr().err)
    assert re.search(pattern, line) and str(cfg) in line, line


HUGE = 20_000_000


def test_huge_unknown_key_refused_fast(tmp_path, capsys):
    key = "x" * HUGE
    t0 = time.perf_counter()
    assert main(["run", "ch2-mimo", "--set", f"{key}=1"]) != 0
    with pytest.raises(UnknownNameError, match="no parameter 'xxx.*characters"):
        scenarios.make("ch2-mimo", **{key: 1})
    assert did_you_mean(key, ["k", "T_s"]) == ""
    elapsed = time.perf_counter() - t0
    line = _one_line(capsys.readouterr().err)
    assert len(line) < 1000 and f"{HUGE} characters" in line
    assert elapsed < 5.0


def test_huge_unknown_key_in_a_config_file_refused_fast(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"'{'y' * (HUGE // 4)}' = 1\n")
    t0 = time.perf_counter()
    assert main(["run", "ch2-mimo", "--config", str(cfg)]) != 0
    assert time.perf_counter() - t0 < 5.0
    assert len(_one_line(capsys.readouterr().err)) < 1000


def test_did_you_mean_still_suggests():
    assert did_you_mean("T_S", ["T_s", "k"]) == "; did you mean 'T_s'?"
    assert did_you_mean("t_finall", ["t_final", "k"]) == "; did you mean 't_final'?"


def test_config_error_is_a_config_error(tmp_path):
    from l1coord.cli import load_config

    cfg = tmp_path / "c.toml"
    cfg.write_text("params = 3\n")
    with pytest.raises(ConfigError, match="c.toml"):
        load_config(str(cfg))
