"""Each benchmark's agreement check on a tiny problem: a baseline that stops computing
the same closed loop as the library fails here, not silently in a timing table.

The benchmark scripts are not a package; they are imported by path.
"""

import importlib.util
import pathlib
import sys

import numpy as np
import pytest

BENCH = pathlib.Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name):
    mod_name = name  # the name Numba's on-disk cache of the script's functions refers to
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    return module


def test_every_benchmark_exposes_an_agreement_check():
    names = sorted(p.stem for p in BENCH.glob("*.py"))
    assert names == [
        "ch2_speed",
        "distributed_realtime",
        "export_step",
        "flocking_scale",
        "framework_speed",
        "neighbor_crossover",
        "output_overhead",
        "sweep_throughput",
        "tune_throughput",
    ]
    for name in names:
        assert callable(_load(name).agreement), name


def test_ch2_baselines_agree_with_the_engine():
    bench = _load("ch2_speed")
    devs = bench.agreement(n_hand=300, n_numpy=300, n_scipy=30)
    assert bench.agrees(devs), devs
    # the check can fail: a disagreeing baseline (or a NaN) is refused
    assert not bench.agrees({**devs, "hand": 1e-6})
    assert not bench.agrees({**devs, "numpy": float("nan")})


def test_exported_step_agrees_with_the_engine():
    bench = _load("export_step")
    check = bench.agreement(n_replay=200, n_drive=300)
    assert bench.agrees(check), check
    assert check["checksum_c"] != 0.0  # the drivers' control moved
    # the check can fail: a differing checksum or a NaN deviation is refused
    assert not bench.agrees({**check, "checksum_c": check["checksum_c"] * (1 + 1e-15)})
    assert not bench.agrees({**check, "replay_deviation": float("nan")})


@pytest.mark.parametrize("n", [50, 300, 3000])
def test_flocking_step_agrees_with_ckdtree_and_dense(n):
    # the serial and the threaded integrators (several parts from 3,000 agents)
    bench = _load("flocking_scale")
    diff = bench.agreement(n)
    assert diff <= bench.TOLERANCE


def test_neighbor_crossover_paths_return_the_same_graph():
    bench = _load("neighbor_crossover")
    sizes = (16, 40, 96)
    check = bench.agreement(sizes)
    assert sorted(check) == list(sizes)
    rng = np.random.default_rng(0)  # the lattices agreement() draws, in the same order
    for n in sizes:
        q = bench.lattice(n, 5.5, rng)
        dist = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=-1)
        pairs = int(np.count_nonzero(dist < 8.4)) - n  # ordered pairs, no self-loops
        assert check[n] == (pairs, True), (n, check[n], pairs)
        assert pairs >= 4 * n  # the flocking density, not an almost empty graph


def test_framework_numpy_and_fused_loops_agree_with_simulate_framework():
    bench = _load("framework_speed")
    check = bench.agreement(n_agents=6, t_final=0.005)
    assert check["ok"], (check["numpy"], check["fused"])
    # the states moved, and differ between agents: the comparison is not trivially true
    ref = check["reference"]
    assert np.abs(ref.x[-1] - ref.x[0]).max() > 1e-4
    assert np.unique(ref.u[-1]).size == ref.u[-1].size
    # the fused loop is the same closed loop: a different gain K_q is detected
    fw = bench.build(6)
    x = bench.fused_run(fw, 0.005, 1e-4)[2]
    n_sample, prm, lead0, kq, kind, PA, L1 = bench.fused_inputs(fw, 1e-4)
    Q, P, X = fw.q0.copy(), fw.p0.copy(), fw.x0.copy()
    bench.fused_loop(50, 1e-4, n_sample, prm, lead0, 0.95 * kq, Q, P, X, kind, PA, L1, 1e6)
    assert np.abs(X - x).max() / np.abs(x).max() > bench.TOL_FUSED


def test_sweep_modes_store_the_same_dataset():
    bench = _load("sweep_throughput")
    assert bench.agreement(runs=3, t_final=0.05) == []


def test_tune_evaluations_are_the_same_serially_and_on_the_cluster():
    bench = _load("tune_throughput")
    assert bench.agreement(workers=2) == []
    # the check can fail: a changed objective term or a missing key is reported
    a = [{"status": "success", "error": 1.0, "elapsed_s": 1.0}]
    assert bench.differences(a, [{**a[0], "elapsed_s": 2.0}]) == []
    assert bench.differences(a, [{**a[0], "error": 1.0 + 1e-15}]) == ["0:error"]
    assert bench.differences(a, [{"status": "success", "elapsed_s": 1.0}]) == ["0:error"]


def test_outputs_written_with_the_figure_worker_equal_the_serial_ones(tmp_path):
    bench = _load("output_overhead")
    assert bench.agreement() == []
    # the comparison sees a one-pixel change of a figure and a changed dataset value
    import xarray as xr
    from PIL import Image

    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        Image.new("RGB", (8, 8), "white").save(tmp_path / d / "f.png")
        xr.Dataset({"x": ("t", np.arange(3.0))}).to_netcdf(tmp_path / d / "r.nc")
    assert bench._same_files(tmp_path / "a", tmp_path / "b") == []
    im = Image.new("RGB", (8, 8), "white")
    im.putpixel((3, 4), (254, 255, 255))
    im.save(tmp_path / "b" / "f.png")
    xr.Dataset({"x": ("t", np.arange(3.0) + [0, 0, 1e-12])}).to_netcdf(tmp_path / "b" / "r.nc")
    assert len(bench._same_files(tmp_path / "a", tmp_path / "b")) == 2


def test_ch2_script_exits_with_status_1_when_a_check_fails(monkeypatch, capsys):
    ch2 = _load("ch2_speed")
    args = ["--t-final", "0.002", "--repeat", "1", "--skip-cli"]
    assert ch2.main(args) == 0
    monkeypatch.setitem(ch2.TOLERANCES, "hand", -1.0)
    assert ch2.main(args) == 1
    assert "agreement: FAILED" in capsys.readouterr().out


def test_framework_script_exits_with_status_1_when_a_check_fails(monkeypatch, capsys):
    fw = _load("framework_speed")
    args = ["--agents", "6", "--t-final", "0.004", "--short", "0.002", "--ideal-every", "2"]
    assert fw.main(args) == 0
    monkeypatch.setattr(fw, "TOL_FUSED", -1.0)
    assert fw.main(args) == 1
    out = capsys.readouterr().out
    assert "DISAGREE" in out and "agreement: FAILED" in out


def test_flocking_script_exits_with_status_1_when_a_check_fails(monkeypatch, capsys):
    flock = _load("flocking_scale")
    monkeypatch.setattr(flock, "SIZES", (100, 1_000, 10_000))
    monkeypatch.setattr(flock, "best_time", lambda fn, repeats: 1.0)  # agreement only
    monkeypatch.setattr(flock, "TOLERANCE", -1.0)
    assert flock.main() == 1
    assert "agreement" in capsys.readouterr().out


def test_distributed_lockstep_run_agrees_with_the_engine():
    pytest.importorskip("zenoh")
    assert _load("distributed_realtime").agreement() <= 1e-9
