"""The l1coord command: list, run, outputs and one-line errors."""

import gc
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
    for name in (
        "fig_2_4_1_outputs.png",
        "fig_2_4_2_internal_states.png",
        "fig_2_4_3_controls.png",
    ):
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    leftovers = [p for p in out.rglob("*") if p.name.endswith(".part")]
    assert not leftovers


def test_config_file_and_seed(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("seed = 3\n[params]\nt_final = 0.2\nT_s = 1e-4\n")
    out = tmp_path / "o"
    assert (
        main(
            ["run", "ch2-mimo", "--config", str(cfg), "--out", str(out), "--quiet", "--no-figures"]
        )
        == 0
    )
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["seed"] == 3 and doc["spec"]["parameters"]["t_final"] == 0.2
    assert doc["metrics"]["sampled_parameters"]["c1"] != 5.0


@pytest.mark.parametrize(
    "argv,pattern",
    [
        (["run", "ch2-mimoo"], "unknown scenario 'ch2-mimoo'; did you mean 'ch2-mimo'"),
        (["run", "ch2-mimo", "--set", "T_S=1e-4"], "no parameter 'T_S'; did you mean 'T_s'"),
        (["run", "ch2-mimo", "--set", "k=fast"], "argument 'k': expected a value of type float"),
        (["run", "ch2-mimo", "--set", "k=-1"], "argument 'k': expected a positive number"),
        (["run", "ch2-mimo", "--set", "reference=sinus"], "argument 'reference'"),
        (["run", "ch2-mimo", "--set", "T_s=1e-4", "--set", "h=3e-5"], "integer multiple"),
        (["run", "ch2-mimo", "--set", "a_m=1"], "argument 'A_m': expected a Hurwitz matrix"),
        (["run", "ch2-mimo", "--set", "kequals"], "expected key=value"),
    ],
)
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
    code = main(
        [
            "run",
            "ch2-mimo",
            "--set",
            "b_m=-1,5",
            "--set",
            "t_final=2",
            "--set",
            "T_s=1e-4",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 1
    assert "diverged at t =" in err and "x[" in err
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["status"] == "diverged"


def test_console_script_runs_in_a_subprocess(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "l1coord.cli", "run", "nope"],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("l1coord: error: unknown scenario 'nope'")


_EXIT_PROBE = """
import atexit, gc, json, sys, threading

def probe():  # registered first, so it runs after the command's own exit handlers
    others = [t.name for t in threading.enumerate()
              if t is not threading.main_thread() and not t.daemon]
    print(json.dumps({"frozen": gc.get_freeze_count(), "gc_enabled": gc.isenabled(),
                      "threads": others}), file=sys.stderr)

atexit.register(probe)
from l1coord.cli import main
sys.argv = ["l1coord", "list"]
sys.exit(main())
"""


def test_the_command_leaves_no_heap_for_the_exit_collections():
    """The console command freezes its heap on the way out, and leaves no thread behind.

    At shutdown the interpreter runs full garbage collections over every live
    object; with the compiler and the scientific stack loaded those traversals
    cost seconds per process.  The finished command moves its heap out of the
    collector's reach and leaves no non-daemon thread for the exit to join.
    """
    proc = subprocess.run(
        [sys.executable, "-c", _EXIT_PROBE],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "ch2-mimo" in proc.stdout
    state = json.loads(proc.stderr.strip().splitlines()[-1])
    assert state["frozen"] > 10_000 and not state["gc_enabled"], state
    assert state["threads"] == [], state


def test_main_called_as_a_function_leaves_the_collector_alone(capsys):
    frozen = gc.get_freeze_count()
    assert main(["list"]) == 0
    assert gc.isenabled() and gc.get_freeze_count() == frozen
    assert "ch2-mimo" in capsys.readouterr().out


# ------------------------------------------------------------ summary, --json, --quiet, progress
def _fake_runner(spec, seed, *, progress=None):
    """A scenario whose metrics mix scalars, short vectors, tables and a long series."""
    import numpy as np

    from l1coord.scenarios import ScenarioOutcome

    t = np.linspace(0.0, 1.0, 200)
    if progress is not None:
        for done in (1, 2, 3):
            progress(done, 3)
    ds = xr.Dataset({"e": (("time",), np.exp(-t))}, coords={"time": t})
    metrics = {
        "final_error": 0.125,
        "per_channel": [0.5, 0.25],
        "status_text": "fine",
        "tracking": {
            "l1": {"max_error": 0.01, "peak_u": 2.0},
            "nominal": {"max_error": 0.2, "peak_u": 1.5},
        },
        "series": {"t": t.tolist(), "e": np.exp(-t).tolist()},
        "per_agent": list(range(50)),
    }
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status="success",
        message="",
        timing={"compile_s": 0.0, "simulate_s": 0.0},
    )


@pytest.fixture
def fake_scenario(monkeypatch):
    from l1coord.scenarios import Param, ScenarioSpec
    from l1coord.scenarios import spec as spec_module

    spec = ScenarioSpec(
        id="fake-metrics",
        title="fake",
        chapter="0",
        figures=(),
        equations=(),
        reproduces="nothing",
        params={"x": Param(1.0, "float", "unused")},
        runner=_fake_runner,
        plotter=lambda outcome, d: [],
    )
    monkeypatch.setitem(spec_module._REGISTRY, spec.id, spec)
    return spec.id


def _numbers_per_line(text):
    import re

    return max(
        len(re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", line)) for line in text.splitlines()
    )


def test_summary_prints_scalars_short_vectors_and_tables_not_series(
    fake_scenario, tmp_path, capsys
):
    assert main(["run", fake_scenario, "--out", str(tmp_path), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "final_error" in out and "0.125" in out and "[0.5, 0.25]" in out
    # a dict of dicts is one table: a header of its columns, one row per inner metric
    lines = out.splitlines()
    head = lines.index("  tracking:")
    assert lines[head + 1].split() == ["l1", "nominal"]
    assert lines[head + 2].split() == ["max_error", "0.01", "0.2"]
    assert not any(
        line.split()[0].startswith(("series", "per_agent")) for line in lines if line.strip()
    )
    assert "3 longer entries only in metrics.json" in out
    assert _numbers_per_line(out) <= 8
    # the written file keeps everything
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert len(doc["metrics"]["series"]["t"]) == 200 and len(doc["metrics"]["per_agent"]) == 50


def test_summary_metrics_keeps_nesting_and_counts_what_it_leaves_out():
    from l1coord.cli import summary_metrics

    kept, left = summary_metrics(
        {
            "a": 1.0,
            "v": [1, 2, 3],
            "long": list(range(9)),
            "deep": {"x": {"y": "z", "s": [0.0] * 100}},
            "only_long": {"s": [0.0] * 100},
            "empty": {},
        }
    )
    assert kept == {"a": 1.0, "v": [1, 2, 3], "deep": {"x": {"y": "z"}}, "empty": {}}
    assert left == 3
    kept, left = summary_metrics({"v": list(range(9))}, max_vector=9)
    assert kept == {"v": list(range(9))} and left == 0


def test_json_prints_one_object_and_nothing_else(tmp_path, capsys):
    out = tmp_path / "j"
    assert main(["run", "ch2-mimo", *SHORT, "--out", str(out), "--json", "--no-figures"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert len(cap.out.strip().splitlines()) == 1
    doc = json.loads(cap.out)
    assert doc["scenario"] == "ch2-mimo" and doc["status"] == "success"
    assert doc["out_dir"] == str(out) and "metrics.json" in doc["files"]
    written = json.loads((out / "metrics.json").read_text())["metrics"]
    assert (
        doc["metrics"]["max_abs_y_minus_r_after_transient"]
        == written["max_abs_y_minus_r_after_transient"]
    )
    assert doc["timing"]["total_s"] >= doc["timing"]["simulate_s"] >= 0


def test_json_of_a_failed_run_still_one_object_and_exit_status(tmp_path, capsys):
    code = main(
        [
            "run",
            "ch2-mimo",
            "--set",
            "b_m=-1,5",
            "--set",
            "t_final=2",
            "--set",
            "T_s=1e-4",
            "--out",
            str(tmp_path),
            "--json",
            "--no-figures",
        ]
    )
    cap = capsys.readouterr()
    assert code == 1
    doc = json.loads(cap.out)
    assert doc["status"] == "diverged" and "diverged at t =" in doc["message"]
    assert "diverged at t =" in cap.err


def test_quiet_prints_nothing_and_excludes_json(tmp_path, capsys):
    assert main(["run", "ch2-mimo", *SHORT, "--out", str(tmp_path), "--quiet", "--no-figures"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    with pytest.raises(SystemExit) as exc:
        main(["run", "ch2-mimo", "--quiet", "--json"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


class _Terminal:
    """A standard error that says it is a terminal and keeps what is written."""

    def __init__(self, tty):
        self.tty, self.parts = tty, []

    def isatty(self):
        return self.tty

    def write(self, text):
        self.parts.append(text)
        return len(text)

    def flush(self):
        pass


@pytest.mark.parametrize("tty", [True, False])
def test_progress_bar_only_on_a_terminal(fake_scenario, tmp_path, monkeypatch, capsys, tty):
    from l1coord import cli

    term = _Terminal(tty)
    monkeypatch.setattr(sys, "stderr", term)
    monkeypatch.setattr(cli._Bar, "delay", 0.0)
    assert main(["run", fake_scenario, "--out", str(tmp_path), "--no-figures"]) == 0
    drawn = "".join(term.parts)
    if tty:
        assert "fake-metrics" in drawn and "/3 [" in drawn
    else:
        assert drawn == ""
    # never with --json or --quiet, even on a terminal
    term.tty, term.parts = True, []
    assert main(["run", fake_scenario, "--out", str(tmp_path), "--no-figures", "--json"]) == 0
    assert main(["run", fake_scenario, "--out", str(tmp_path), "--no-figures", "--quiet"]) == 0
    assert "".join(term.parts) == ""
    capsys.readouterr()


def test_library_runs_are_silent_and_report_progress_through_the_callback(capfd):
    from l1coord import scenarios
    from l1coord.errors import ParameterTypeError
    from l1coord.scenarios.ch2 import build_ch2
    from l1coord.sim import simulate

    spec = scenarios.make("ch2-mimo", t_final=2.5, T_s=1e-4)
    scenarios.run(spec)
    cap = capfd.readouterr()
    assert cap.out == "" and cap.err == ""
    calls = []
    scenarios.run(spec, progress=lambda done, total: calls.append((done, total)))
    assert capfd.readouterr().err == ""
    # steps done out of the run's steps, rising to the total, after each chunk of steps
    total = round(2.5 / 1e-4)
    done = [d for d, _ in calls]
    assert len(calls) > 1 and all(t == total for _, t in calls)
    assert done == sorted(set(done)) and 0 < done[0] and done[-1] == total
    plant, ctrl, ref = build_ch2(dict(spec.values))
    with pytest.raises(ParameterTypeError, match="progress"):
        simulate(plant, ctrl, ref, t_final=0.01, progress=True)
    with pytest.raises(ParameterTypeError, match="progress"):
        scenarios.run(spec, progress="yes")


def test_sweep_json_and_progress_callback(tmp_path, capsys):
    from l1coord.sweeps import SweepSpec, run_sweep

    argv = [
        "sweep",
        "ch2-mimo",
        "--grid",
        "k=40,80",
        "--set",
        "t_final=0.2",
        "--set",
        "T_s=1e-4",
        "--executor",
        "serial",
        "--out",
        str(tmp_path / "s"),
        "--json",
        "--no-figures",
    ]
    assert main(argv) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert cap.err == "" and len(cap.out.strip().splitlines()) == 1
    assert doc["n_runs"] == 2 and doc["n_run_now"] == 2 and doc["n_failed"] == 0
    assert doc["path"].endswith("sweep.nc")
    calls = []
    sweep = SweepSpec(
        "ch2-mimo", grid={"k": [40.0, 80.0, 160.0]}, params={"t_final": 0.2, "T_s": 1e-4}
    )
    run_sweep(
        sweep,
        tmp_path / "s",
        executor="serial",
        batch_size=1,
        study=False,
        progress=lambda done, total: calls.append((done, total)),
    )
    # two runs were stored by the command above: reported first, then the new one
    assert calls == [(2, 3), (3, 3)]
