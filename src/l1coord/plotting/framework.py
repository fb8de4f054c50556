"""Figures of the chapter-5 framework scenarios: real agents against their ideal agents.

One figure set per scenario run (all trackers of the run side by side):

* :func:`plot_real_and_ideal` -- paths of the real agents (solid) over the ideal
  agents' (dashed), one panel per tracker;
* :func:`plot_tracking_errors` -- ``||q_i - q_i^id||`` over time per agent, one
  panel per tracker (logarithmic axis);
* :func:`plot_coordination` -- each coordination metric over time for every
  tracker against the ideal network's;
* :func:`plot_controls` -- ``||u_i||`` over time per agent, one panel per tracker;
* :func:`plot_framework_outcome` -- all of the above plus ``animation.gif``
  (:func:`l1coord.plotting.network.animate_network` with the ideal agents as
  ghosts), as the scenarios' plotter.

Large groups (more than :data:`MAX_DRAWN_AGENTS` agents) stay legible: the
paths of an evenly spaced subset of the agents over the density of the final
real positions, error and control bands over the agents (median, 5-95 %
band, maximum) instead of one line per agent, and an animation of small dots
without graph edges or ideal ghosts.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array
from ..errors import ValidationError, describe
from ..sim.result import atomic_write
from .common import new_figure, save_figure
from .network import animate_network
from .workers import submit, wait_all

if TYPE_CHECKING:
    from ..scenarios.spec import ScenarioOutcome

__all__ = [
    "MAX_DRAWN_AGENTS",
    "drawn_agents",
    "plot_real_and_ideal",
    "plot_tracking_errors",
    "plot_coordination",
    "plot_controls",
    "plot_framework_outcome",
    "tracker_animation",
    "animation_gif",
]

_COLORS = {"ideal": "0.2", "l1": "#1f77b4", "nominal": "#d62728", "mrac": "#2ca02c"}

MAX_DRAWN_AGENTS = 200
"""Agents drawn one by one (paths, per-agent lines, animated with edges) at most; larger
groups are drawn by subsets, densities and bands."""


def drawn_agents(n: int, most: int = MAX_DRAWN_AGENTS) -> np.ndarray:
    """Indices of the agents whose paths are drawn: all ``n``, or ``most`` evenly spaced."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, most)).astype(int))


def _band(ax, t, vals, color, log=False) -> None:
    # (T, N) values over the agents: median line, 5-95 % band, maximum (thin)
    lo, med, hi = np.nanpercentile(vals, [5, 50, 95], axis=1)
    top = np.nanmax(vals, axis=1)
    if log:
        lo, med, hi, top = (np.maximum(x, 1e-12) for x in (lo, med, hi, top))
        ax.set_yscale("log")
    ax.fill_between(t, lo, hi, color=color, alpha=0.3, lw=0, label="5-95 %")
    ax.plot(t, med, color=color, lw=1.0, label="median")
    ax.plot(t, top, color=color, lw=0.6, ls=":", label="max")


def _by_tracker(name: str, mapping: Mapping[str, np.ndarray]) -> dict:
    if not mapping:
        raise ValidationError(describe(name, "at least one tracker", "none"))
    return {k: np.asarray(v, dtype=float) for k, v in mapping.items()}


def plot_real_and_ideal(
    path: str | os.PathLike,
    q: Mapping[str, np.ndarray],
    q_ideal: ArrayLike,
    *,
    leader: ArrayLike | None = None,
    title: str = "",
) -> pathlib.Path:
    """Paths in the plane: real agents (solid) over their ideal agents (dashed grey).

    Parameters
    ----------
    path : path-like
    q : mapping tracker -> (T, N, dim) array
        Real positions under each tracker.
    q_ideal : (T, N, dim) array_like
        Ideal positions (the same under every tracker).
    leader : (T, dim) array_like, optional
    title : str
    """
    q = _by_tracker("q", q)
    qi = as_array("q_ideal", q_ideal, ndim=3, finite=False)
    fig, axes = new_figure(1, len(q), width=4.6, height=4.4)
    n = qi.shape[1]
    drawn = drawn_agents(n)
    for ax, (name, qq) in zip(axes[0], q.items()):
        if drawn.size < n:  # the density of the final positions under the drawn paths
            end = qq[-1][np.all(np.isfinite(qq[-1]), axis=1)]
            if end.size:
                ax.hexbin(end[:, 0], end[:, 1], gridsize=40, cmap="Greys", mincnt=1, lw=0)
        for i in drawn:
            ax.plot(qi[:, i, 0], qi[:, i, 1], "--", color="0.6", lw=0.8)
            ax.plot(qq[:, i, 0], qq[:, i, 1], color=_COLORS.get(name, "C0"), lw=0.8)
        ax.plot(qi[0, drawn, 0], qi[0, drawn, 1], "o", mfc="none", mec="0.3", ms=4)
        ax.plot(qq[-1, drawn, 0], qq[-1, drawn, 1], "o", color=_COLORS.get(name, "C0"), ms=3)
        if leader is not None:
            lead = np.asarray(leader, float)
            ax.plot(lead[:, 0], lead[:, 1], ":", color="k", lw=1.0)
            ax.plot(lead[-1, 0], lead[-1, 1], "*", color="k", ms=9)
        ax.set_aspect("equal", adjustable="datalim")
        what = f"{name}: real (solid) / ideal (dashed)"
        if drawn.size < n:
            what += f"\n{drawn.size} of {n:,} agents; grey: final density"
        ax.set_title(what, fontsize=9)
        ax.set_xlabel("x [m]")
    axes[0, 0].set_ylabel("y [m]")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def plot_tracking_errors(
    path: str | os.PathLike, t: ArrayLike, err: Mapping[str, np.ndarray], *, title: str = ""
) -> pathlib.Path:
    """``||q_i - q_i^id||`` against time, one line per agent and one panel per tracker.

    ``err`` maps a tracker to a ``(T, N)`` array.
    """
    t = as_array("t", t, ndim=1)
    err = _by_tracker("err", err)
    fig, axes = new_figure(len(err), 1, height=2.1)
    top = max(float(np.nanmax(e)) for e in err.values())
    for ax, (name, e) in zip(axes[:, 0], err.items()):
        if e.shape[1] > MAX_DRAWN_AGENTS:
            _band(ax, t, e, _COLORS.get(name, "C0"), log=True)
            ax.legend(fontsize=6, loc="best")
        else:
            ax.semilogy(t, np.maximum(e, 1e-12), color=_COLORS.get(name, "C0"), lw=0.6, alpha=0.7)
        ax.set_ylim(max(1e-6, top * 1e-5), top * 2)
        ax.set_ylabel(f"{name}\n||q_i - q_i^id|| [m]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title, fontsize=10)
    return save_figure(fig, path)


def plot_coordination(
    path: str | os.PathLike,
    t: ArrayLike,
    series: Mapping[str, Mapping[str, np.ndarray]],
    *,
    log: tuple[str, ...] = (),
    title: str = "",
) -> pathlib.Path:
    """Coordination metrics against time: every tracker against the ideal network (dashed).

    ``series`` maps a metric name to a mapping ``{"ideal": (T,), tracker: (T,), ...}``;
    metrics named in ``log`` use a logarithmic axis.
    """
    t = as_array("t", t, ndim=1)
    if not series:
        raise ValidationError(describe("series", "at least one metric", "none"))
    fig, axes = new_figure(len(series), 1, height=1.9)
    for ax, (metric, by) in zip(axes[:, 0], series.items()):
        for name, vals in by.items():
            v = np.asarray(vals, float)
            style = dict(
                color=_COLORS.get(name, None),
                lw=1.6 if name == "ideal" else 1.0,
                ls="--" if name == "ideal" else "-",
                label=name,
            )
            if metric in log:
                ax.semilogy(t, np.maximum(v, 1e-12), **style)
            else:
                ax.plot(t, v, **style)
        ax.set_ylabel(metric.replace("_", " "), fontsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=4, loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title, fontsize=10)
    return save_figure(fig, path)


def plot_controls(
    path: str | os.PathLike, t: ArrayLike, u: Mapping[str, np.ndarray], *, title: str = ""
) -> pathlib.Path:
    """``||u_i(t)||`` per agent, one panel per tracker; ``u`` maps a tracker to ``(T, N, dim)``."""
    t = as_array("t", t, ndim=1)
    u = _by_tracker("u", u)
    fig, axes = new_figure(len(u), 1, height=2.1)
    for ax, (name, uu) in zip(axes[:, 0], u.items()):
        norms = np.linalg.norm(uu, axis=-1)
        if norms.shape[1] > MAX_DRAWN_AGENTS:
            _band(ax, t, norms, _COLORS.get(name, "C0"))
            ax.legend(fontsize=6, loc="best")
        else:
            ax.plot(t, norms, color=_COLORS.get(name, "C0"), lw=0.6, alpha=0.7)
        ax.set_ylabel(f"{name}\n||u_i||", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title, fontsize=10)
    return save_figure(fig, path)


def animation_gif(options: Mapping, path_name: str = "animation.gif") -> bytes:
    """The bytes of :func:`~l1coord.plotting.network.animate_network` with the keyword
    arguments ``options`` (those :func:`tracker_animation` gives).

    Rendered into a temporary directory, so the GIF can be made before the
    directory it belongs in exists (while a run still simulates its other
    trackers) and written there later.
    """
    with tempfile.TemporaryDirectory() as tmp:
        return animate_network(pathlib.Path(tmp) / path_name, **options).read_bytes()


def tracker_animation(
    t: ArrayLike,
    q: ArrayLike,
    q_ideal: ArrayLike,
    leader: ArrayLike | None,
    *,
    values: Mapping,
    tracker: str,
    title: str,
    adjacency: ArrayLike | None = None,
    radius: float | None = None,
) -> dict:
    """Keyword arguments of :func:`~l1coord.plotting.network.animate_network` for the
    animation of one tracker's real agents over their ideal agents.

    The records where every real position is finite are drawn; ``values`` holds
    the scenario's ``animation_frames`` and ``animation_fps``.  A group of more than
    :data:`MAX_DRAWN_AGENTS` agents is drawn as small dots, without edges or ghosts.
    """
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    good = np.isfinite(t) & np.all(np.isfinite(q), axis=(1, 2))
    edges = (
        {"adjacency": adjacency}
        if adjacency is not None
        else {"radius": radius}
        if radius is not None
        else {}
    )
    n = q.shape[1]
    large = n > MAX_DRAWN_AGENTS
    return {
        "t": t[good],
        "q": q[good],
        "ghosts": None if large else np.asarray(q_ideal, float)[good],
        "leader": None if leader is None else np.asarray(leader, float)[good],
        "frames": values["animation_frames"],
        "fps": values["animation_fps"],
        "title": f"{title} ({tracker}; {n:,} agents)"
        if large
        else f"{title} ({tracker}; ideal faded)",
        **({"marker_size": max(0.5, 4.0 * np.sqrt(MAX_DRAWN_AGENTS / n))} if large else edges),
    }


def plot_framework_outcome(
    outcome: ScenarioOutcome, figures_dir: str | os.PathLike
) -> list[pathlib.Path]:
    """The figures and the animation of a framework scenario outcome.

    Uses ``outcome.dataset`` (dimensions ``(tracker, time, agent, axis)``) and
    ``outcome.extra`` (``series``, ``adjacency`` or ``radius``, ``values``).
    ``outcome.extra["animation"]``, when present, is the handle
    (:func:`~l1coord.plotting.workers.submit`) of the animation's
    :func:`animation_gif`, started by the runner once the animated tracker had
    run; otherwise the animation is made here.  Within
    :func:`~l1coord.plotting.workers.render_workers`, the figures are drawn by
    the worker processes, in parallel; otherwise here, one after the other.
    """
    ds = outcome.dataset
    ex = outcome.extra
    out = pathlib.Path(figures_dir)
    names = [str(k) for k in ds["tracker"].values]
    t = ds["time"].values
    ok = np.isfinite(t)
    t = t[ok]
    sel = {k: ds.sel(tracker=k).isel(time=np.flatnonzero(ok)) for k in names}
    leader = ds["q_leader"].values[ok] if "q_leader" in ds else None
    title = outcome.spec.id
    values = ex["values"]
    who = values["animation_tracker"] if values["animation_tracker"] in names else "l1"
    # every figure through submit: drawn by the figure workers when there are any (in the
    # order given, longest first), else here, one after the other; all arguments are made
    # before the first is submitted, so a bad one leaves nothing drawing
    calls = [
        (
            plot_real_and_ideal,
            (out / "trajectories.png", {k: sel[k]["q"].values for k in names}),
            {"q_ideal": sel[names[0]]["q_ideal"].values, "leader": leader, "title": title},
        ),
        (
            plot_tracking_errors,
            (out / "tracking_error.png", t, {k: sel[k]["tracking_error"].values for k in names}),
            {"title": title},
        ),
        (
            plot_coordination,
            (
                out / "coordination.png",
                t,
                {
                    m: {k: np.asarray(v)[ok] for k, v in by.items()}
                    for m, by in ex["series"].items()
                },
            ),
            {"log": tuple(ex.get("log", ())), "title": title},
        ),
        (
            plot_controls,
            (out / "controls.png", t, {k: sel[k]["u"].values for k in names}),
            {"title": title},
        ),
    ]
    made = ex.get("animation")  # a Rendering of animation_gif, started by the runner
    if made is None:
        calls.insert(
            0,
            (
                animate_network,
                (out / "animation.gif",),
                tracker_animation(
                    t,
                    sel[who]["q"].values,
                    sel[who]["q_ideal"].values,
                    leader,
                    values=values,
                    tracker=who,
                    title=title,
                    adjacency=ex.get("adjacency"),
                    radius=ex.get("radius"),
                ),
            ),
        )
    handles = [submit(fn, *args, kwargs=kwargs) for fn, args, kwargs in calls]
    if made is not None:
        handles.insert(0, made)
    animation, *paths = wait_all(handles)
    if isinstance(animation, bytes):
        data = animation
        animation = atomic_write(
            out / "animation.gif", lambda tmp: pathlib.Path(tmp).write_bytes(data)
        )
    return [*paths, animation]
