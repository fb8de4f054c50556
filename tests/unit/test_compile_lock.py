"""Processes that first call the same generated module at once compile it once: the
first call is made under the module's file lock, so the second process waits and
loads the machine code from Numba's cache."""

import os
import subprocess
import sys
import textwrap
import time
import uuid

CHILD = textwrap.dedent(
    """
    import os, pathlib, sys, time
    from l1coord.sim.codegen import compile_loop, first_call

    template = '''
    @njit(cache=True)
    def f(x):
        s = 0.0
        for i in range(10):
            s += math.sin(x + i) * math.cos(x - i) + math.exp(-abs(x * i))  # TOKEN
        return s
    '''.replace("TOKEN", sys.argv[1])
    module = compile_loop(template, {}, name="locktest")
    go = pathlib.Path(sys.argv[2])
    pathlib.Path(sys.argv[3]).touch()  # ready
    while not go.exists():  # both processes make the first call at the same moment
        time.sleep(0.005)
    with first_call(module):
        value = module.f(0.5)
    print(module.f.stats.cache_misses.get((module.f.signatures[0]), 0), value)
    """
)


def test_two_processes_compile_a_new_module_once(tmp_path):
    env = dict(os.environ, L1COORD_CACHE_DIR=str(tmp_path / "loops"))
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    token = uuid.uuid4().hex  # a module no cache has seen
    go = tmp_path / "go"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, token, str(go), str(tmp_path / f"ready{i}")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    deadline = time.monotonic() + 120
    while not all((tmp_path / f"ready{i}").exists() for i in range(2)):
        assert time.monotonic() < deadline, "the processes did not start"
        time.sleep(0.01)
    go.touch()
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err
    misses = [int(out.split()[0]) for out, _ in outs]
    values = {out.split()[1] for out, _ in outs}
    assert sorted(misses) == [0, 1]  # one compiled, the other loaded its machine code
    assert len(values) == 1
