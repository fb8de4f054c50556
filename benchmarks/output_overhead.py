"""End-to-end time of ``l1coord run ch6-flocking-switching`` against its simulate time.

What is measured
----------------
Two runs of the command in a fresh process each, the first to fill the compile
caches (Numba's and the generated loops'), the second timed: its wall-clock time
from process start to exit (interpreter start, imports, loading the compiled
loops, simulating the three trackers, the coordination metrics, ``result.nc``,
four figures, the animation and ``metrics.json``) against the ``simulate_s`` it
reports.  The ratio end-to-end / simulate is the number to watch: the output of
a run should cost a small fraction of its simulation.

Agreement: the files a run writes with the figure worker (as the command does:
the animation drawn while the other trackers simulate, the dataset and some
figures written by the worker) are the files it writes without one, with the
same content (every image and every animation frame decoded and compared pixel
for pixel, the datasets value for value, ``metrics.json`` but its timing);
:func:`agreement` checks that (the test suite runs it too, and the script
exits with status 1 when it fails).

Run: ``python benchmarks/output_overhead.py`` (the default 30 s horizon takes
about two end-to-end runs; ``--t-final 5`` for a shorter check).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

SCENARIO = "ch6-flocking-switching"


def cli_run(out: pathlib.Path, settings: dict) -> tuple[float, dict]:
    """Run the command in a fresh process; its wall-clock time and its ``--json`` report."""
    exe = shutil.which("l1coord")  # the installed command, else the same entry point
    cmd = (
        [exe]
        if exe
        else [sys.executable, "-c", "import sys; from l1coord.cli import main; sys.exit(main())"]
    )
    args = [*cmd, "run", SCENARIO, "--out", str(out), "--json"]
    for k, v in settings.items():
        args += ["--set", f"{k}={v}"]
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"l1coord run failed ({done.returncode}): {done.stderr.strip()}")
    return wall, json.loads(done.stdout)


def _same_files(a: pathlib.Path, b: pathlib.Path) -> list[str]:
    """Differences between two output directories (names, images, datasets)."""
    import xarray as xr
    from PIL import Image

    def names(d):
        return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file())

    bad = []
    if names(a) != names(b):
        return [f"files differ: {names(a)} vs {names(b)}"]
    for rel in names(a):
        pa, pb = a / rel, b / rel
        if rel.endswith((".png", ".gif")):
            with Image.open(pa) as ia, Image.open(pb) as ib:
                n = getattr(ia, "n_frames", 1)
                if n != getattr(ib, "n_frames", 1):
                    bad.append(f"{rel}: frame counts differ")
                    continue
                for k in range(n):
                    ia.seek(k)
                    ib.seek(k)
                    if not np.array_equal(
                        np.asarray(ia.convert("RGB")), np.asarray(ib.convert("RGB"))
                    ):
                        bad.append(f"{rel}: frame {k} differs")
                        break
        elif rel.endswith(".nc"):
            with xr.open_dataset(pa) as da, xr.open_dataset(pb) as db:
                if not da.identical(db):
                    bad.append(f"{rel}: datasets differ")
    return bad


def agreement(settings: dict | None = None) -> list[str]:
    """Run and write the scenario without and with the figure worker; the differences.

    The second run is the command's path: the worker started before the run,
    the animation drawn there while the other trackers simulate, the dataset
    and some figures written there while this process draws the others.
    ``settings`` override the scenario's parameters (default: its quick
    variant, 0.5 s long with 4 animation frames).  Returns an empty list when
    the two output directories agree (``metrics.json`` apart from its timing).
    """
    from l1coord import scenarios
    from l1coord.plotting.workers import render_workers

    if settings is None:
        settings = {**scenarios.get(SCENARIO).quick, "t_final": 0.5, "animation_frames": 4}
    spec = scenarios.make(SCENARIO, **settings)
    with tempfile.TemporaryDirectory() as tmp:
        here, there = pathlib.Path(tmp, "serial"), pathlib.Path(tmp, "worker")
        scenarios.write_outputs(scenarios.run(spec, None), here)
        with render_workers(1):
            scenarios.write_outputs(scenarios.run(spec, None), there)
        bad = _same_files(here, there)
        docs = [json.loads((d / "metrics.json").read_text()) for d in (here, there)]
        for doc in docs:
            doc.pop("timing")
        if docs[0] != docs[1]:
            bad.append("metrics.json differs (beyond its timing)")
    return bad


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--t-final", type=float, default=None, help="horizon [s]")
    parser.add_argument("--n-agents", type=int, default=None, help="group size")
    args = parser.parse_args(argv)
    settings = {}
    if args.t_final is not None:
        settings["t_final"] = args.t_final
    if args.n_agents is not None:
        settings["n_agents"] = args.n_agents
    with tempfile.TemporaryDirectory() as tmp:
        cli_run(pathlib.Path(tmp, "warm"), settings)  # fills the compile caches
        wall, doc = cli_run(pathlib.Path(tmp, "timed"), settings)
    t = doc["timing"]
    sim = t["simulate_s"]
    print(f"{SCENARIO} {settings or '(defaults)'}, cpus={os.cpu_count()}")
    print(f"  simulate_s (reported)   {sim:8.2f} s")
    print(f"  compile_s (cache load)  {t['compile_s']:8.2f} s")
    print(f"  in-command total        {t['total_s']:8.2f} s")
    print(f"  end to end (process)    {wall:8.2f} s")
    print(f"  ratio end-to-end / simulate = {wall / sim:.2f}")
    bad = agreement()
    print("agreement (serial vs worker outputs):", "OK" if not bad else "DISAGREE")
    for line in bad:
        print("  ", line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
