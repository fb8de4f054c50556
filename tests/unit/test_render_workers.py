"""Figures rendered in a worker process: the same files as rendered in the caller, errors
passed back, and a lost worker replaced by the caller."""

import math
import os
import signal

import numpy as np
import pytest
import xarray as xr
from PIL import Image

from l1coord import scenarios
from l1coord.errors import ValidationError
from l1coord.plotting.framework import plot_framework_outcome
from l1coord.plotting.workers import render_workers, submit, wait_all
from l1coord.scenarios.spec import ScenarioOutcome


def test_submit_runs_in_a_worker_inside_the_block_and_here_outside():
    here = os.getpid()
    assert submit(os.getpid).result() == here
    with render_workers(1):
        there = submit(os.getpid).result()
        assert there != here
        with pytest.raises(ValueError, match="math domain"):
            submit(math.sqrt, -1.0).result()
        # one failure does not stop the others from being waited for
        with pytest.raises(ValueError):
            wait_all([submit(math.sqrt, 4.0), submit(math.sqrt, -1.0), submit(os.getpid)])
        assert wait_all([submit(math.sqrt, 4.0), submit(os.getpid)]) == [2.0, there]


def test_a_lost_worker_is_replaced_by_the_caller():
    with render_workers(1):
        pid = submit(os.getpid).result()
        os.kill(pid, signal.SIGKILL)
        assert submit(os.getpid).result() == os.getpid()


def _outcome(frames=6):
    rng = np.random.default_rng(3)
    names = ["l1", "nominal", "mrac"]
    T, N = 40, 5
    t = np.linspace(0.0, 2.0, T)
    qi = rng.normal(size=(T, N, 2)).cumsum(0) * 0.3 + np.arange(N)[:, None] * 3.0
    q = qi[None] + rng.normal(size=(3, T, N, 2)) * 0.05
    u = rng.normal(size=(3, T, N, 2))
    ax = ("tracker", "time", "agent", "axis")
    ds = xr.Dataset(
        {
            "q": (ax, q),
            "q_ideal": (ax, np.broadcast_to(qi, q.shape).copy()),
            "u": (ax, u),
            "tracking_error": (ax[:3], np.linalg.norm(q - qi, axis=-1)),
            "q_leader": (("time", "axis"), qi.mean(axis=1)),
        },
        coords={"tracker": names, "time": t},
    )
    series = {
        "cohesion_radius": {
            k: np.linspace(1, 2, T) * (i + 1) for i, k in enumerate(["ideal", *names])
        }
    }
    spec = scenarios.get("ch6-flocking-switching").replace(animation_frames=frames)
    return ScenarioOutcome(
        spec=spec,
        seed=None,
        dataset=ds,
        metrics={},
        extra={"series": series, "radius": 4.0, "values": spec.sampled_values(None)},
    )


def test_framework_figures_from_a_worker_equal_those_rendered_here(tmp_path):
    out = _outcome(frames=6)
    here = plot_framework_outcome(out, tmp_path / "here")
    with render_workers(2):
        there = plot_framework_outcome(out, tmp_path / "there")
    assert (
        [p.name for p in here]
        == [p.name for p in there]
        == [
            "trajectories.png",
            "tracking_error.png",
            "coordination.png",
            "controls.png",
            "animation.gif",
        ]
    )
    for a, b in zip(here, there):
        with Image.open(a) as ia, Image.open(b) as ib:
            n = getattr(ia, "n_frames", 1)
            assert n == getattr(ib, "n_frames", 1)
            for k in range(n):
                ia.seek(k)
                ib.seek(k)
                np.testing.assert_array_equal(
                    np.asarray(ia.convert("RGB")), np.asarray(ib.convert("RGB"))
                )
    with Image.open(there[-1]) as gif:
        assert gif.format == "GIF" and gif.n_frames == 6
    assert sorted(p.name for p in (tmp_path / "there").iterdir()) == sorted(p.name for p in there)


def test_a_failing_figure_leaves_nothing_written_by_the_worker_behind(tmp_path):
    out = _outcome()
    out.extra["series"] = {}  # the coordination figure, drawn by a worker, refuses no metric
    with render_workers(2), pytest.raises(ValidationError, match="series"):
        plot_framework_outcome(out, tmp_path / "figs")
    # the other figures were finished (not half-written) before the error propagated
    left = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert left == ["animation.gif", "controls.png", "tracking_error.png", "trajectories.png"]


def test_bad_figure_arguments_start_no_figure(tmp_path):
    out = _outcome()
    del out.extra["series"]
    with render_workers(1), pytest.raises(KeyError):
        plot_framework_outcome(out, tmp_path / "figs")
    assert not (tmp_path / "figs").exists()
