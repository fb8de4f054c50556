"""Ctrl-C and SIGTERM: one line, cleaned-up outputs, exit 130 / 143, and promptly."""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")

LIMIT = 120  # bound on every wait: a loaded machine compiles slowly


def _wait_for(path: pathlib.Path, proc: subprocess.Popen) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < LIMIT, "the run never started"
        time.sleep(0.02)


def _only_line(err: str) -> str:
    lines = [
        ln
        for ln in err.splitlines()
        if ln.strip() and not ln.startswith("simulate:") and "step/s" not in ln
    ]
    assert len(lines) == 1 and "Traceback" not in err, err[-3000:]
    return lines[0]


@pytest.mark.parametrize(
    "sig,code,word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")]
)
def test_signal_during_a_run_cleans_up_and_exits(tmp_path, sig, code, word):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "l1coord.cli",
            "run",
            "ch2-mimo",
            "--set",
            "t_final=200",
            "--no-figures",
            "--out",
            str(out),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(tmp_path / ".run.lock", proc)  # in main, the output directory locked
        time.sleep(1.0)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=LIMIT)
    finally:
        proc.kill()
    assert proc.returncode == code
    assert word in _only_line(err)
    assert list(tmp_path.iterdir()) == []  # no partial run, no staging, no lock


_IMPORT = textwrap.dedent("""
    import os, signal, sys
    from l1coord.cli import main
    N = int(sys.argv[1])
    seen = [0]
    def hook(event, args):  # Ctrl-C at the N-th import the command makes
        if event == "import":
            seen[0] += 1
            if seen[0] == N:
                os.kill(os.getpid(), signal.SIGINT)
    sys.addaudithook(hook)
    sys.argv = ["l1coord", "run", "ch2-mimo", "--set", "t_final=0.01", "--no-figures",
                "--out", sys.argv[2]]
    sys.exit(main())
""")


@pytest.mark.parametrize("nth", [1, 3, 40, 1500])
def test_ctrl_c_during_the_lazy_imports_gives_one_line(tmp_path, nth):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", _IMPORT, str(nth), str(out)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        check=False,
    )
    assert proc.returncode == 130, proc.stderr[-3000:]
    assert "interrupted" in _only_line(proc.stderr)
    assert list(tmp_path.iterdir()) == []


_CALLBACK = textwrap.dedent("""
    import ctypes, os, signal, sys
    from l1coord.cli import main
    libc = ctypes.CDLL(None)
    CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)

    def compare(a, b):  # Python called back from C code, as LLVM calls Numba's hooks
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10000):
            pass
        return 0

    cmp = CMP(compare)
    seen = [0]
    def hook(event, args):
        if event == "import":
            seen[0] += 1
            if seen[0] == 200:
                values = (ctypes.c_int * 2)(2, 1)
                libc.qsort(values, 2, ctypes.sizeof(ctypes.c_int), cmp)
    sys.addaudithook(hook)
    sys.argv = ["l1coord", "run", "ch2-mimo", "--set", "t_final=0.01", "--no-figures",
                "--out", sys.argv[1]]
    sys.exit(main())
""")


def test_ctrl_c_inside_a_callback_from_c_is_not_lost(tmp_path):
    # the exception raised in the callback is swallowed by its C caller ("Exception
    # ignored ..."): it must still stop the command, in one line
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", _CALLBACK, str(out)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        check=False,
    )
    assert proc.returncode == 130, proc.stderr[-3000:]
    assert "interrupted" in _only_line(proc.stderr)
    assert list(tmp_path.iterdir()) == []


_BATCH = textwrap.dedent("""
    import signal, sys, time
    import numpy as np
    # the default Ctrl-C handling of a fresh interpreter, whatever signal state this
    # process inherited from the test runner (shown on the "ready" line)
    inherited = (signal.getsignal(signal.SIGINT), signal.SIGINT in signal.pthread_sigmask(
        signal.SIG_BLOCK, []))
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
    from l1coord.l1 import L1OutputFeedback
    from l1coord.models import Ch2MimoPlant
    from l1coord.references import Sinusoid
    from l1coord.sim import simulate_batch

    ctrl = L1OutputFeedback(A_m=-100 * np.eye(2), B_m=np.diag([1.0, 5.0]), W=-np.eye(2),
                            k=80.0, T_s=1e-4)
    cases = [(Ch2MimoPlant(), ctrl, Sinusoid())] * 4
    simulate_batch(cases, t_final=0.01, threads=1)  # compile (or load) first
    print("ready", *inherited, flush=True)
    try:
        simulate_batch(cases, t_final=2000.0, record_every=100000, threads=1)
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted", time.perf_counter(), flush=True)
""")


def test_ctrl_c_stops_a_serial_batch_within_about_a_second():
    proc = subprocess.Popen([sys.executable, "-c", _BATCH], stdout=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        ready = proc.stdout.readline()
        assert ready.split()[:1] == ["ready"], ready
        assert time.monotonic() - t0 < LIMIT
        time.sleep(1.0)
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        line = proc.stdout.readline().split()
        proc.wait(timeout=LIMIT)
    finally:
        proc.kill()
        proc.wait(timeout=LIMIT)
        proc.stdout.close()
    assert line[0] == "interrupted", (line, ready)  # not "finished": the batch was stopped
    assert float(line[1]) - sent < 2.0  # seconds from Ctrl-C to the exception


def test_ctrl_c_stops_a_serial_sweep(tmp_path):
    out = tmp_path / "sw"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "l1coord.cli",
            "sweep",
            "ch2-mimo",
            "--executor",
            "serial",
            "--seeds",
            "4",
            "--batch-size",
            "4",
            "--set",
            "t_final=400",
            "--set",
            "record_every=100000",
            "--quiet",
            "--out",
            str(out),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(tmp_path / ".sw.lock", proc)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=LIMIT)
    finally:
        proc.kill()
    assert proc.returncode == 130
    assert "interrupted" in _only_line(err)
    assert list(tmp_path.iterdir()) == []  # nothing stored yet: nothing left
