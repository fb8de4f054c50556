"""Figures and animations of multi-agent networks (ideal agents, and real agents over them).

Everything is drawn with matplotlib's object API (no GUI backend) and written
atomically through :func:`l1coord.sim.result.atomic_write`:

* :func:`plot_trajectories` — the paths of the agents in the plane (the first two
  axes), start and end marked, the graph edges at the end, obstacles and the
  leader's path;
* :func:`plot_metrics` — coordination metrics against time, one panel each;
* :func:`animate_network` — a GIF of the agents with their graph edges, the
  obstacles, the leader and, optionally, a second faded set of positions
  (``ghosts``: the chapter-5 framework draws the real agents over their ideal
  agents).

Edges are given in one of three ways: a fixed ``adjacency`` matrix
(``a_ij > 0``: agent ``i`` listens to agent ``j``; drawn undirected), a
proximity ``radius`` (the disk graph of the drawn positions), or
``edges_fn(positions) -> (E, 2)`` integer pairs.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array, positive, positive_int
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..sim.result import atomic_write
from .common import new_figure, render_frames, save_figure, write_gif

if TYPE_CHECKING:
    from ..cooperative import FlockingAlgorithm3

__all__ = [
    "Obstacles",
    "animate_network",
    "plot_trajectories",
    "plot_metrics",
    "adjacency_edges",
    "proximity_edges",
]

_AGENT = "#1f77b4"
_GHOST = "#9ecae1"
_LEADER = "#d62728"
_OBSTACLE = "#7f7f7f"


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Obstacles to draw: balls (discs in the plane) and half-space walls.

    Parameters
    ----------
    sphere_centres : (K, dim) array_like
    sphere_radii : (K,) array_like
    wall_points : (W, dim) array_like
    wall_normals : (W, dim) array_like
        A wall is ``{x : (x - y) . a <= 0}``, ``a`` pointing into free space.
    """

    sphere_centres: np.ndarray | None = None
    sphere_radii: np.ndarray | None = None
    wall_points: np.ndarray | None = None
    wall_normals: np.ndarray | None = None

    def __post_init__(self):
        def pts(name):
            v = getattr(self, name)
            arr = (
                np.zeros((0, 2))
                if v is None or np.size(v) == 0
                else as_array(name, np.atleast_2d(v), ndim=2)
            )
            object.__setattr__(self, name, arr)
            return arr

        c = pts("sphere_centres")
        r = (
            np.zeros(0)
            if self.sphere_radii is None
            else as_array("sphere_radii", self.sphere_radii).reshape(-1)
        )
        if r.shape[0] != c.shape[0]:
            raise ShapeError(
                describe("sphere_radii", f"{c.shape[0]} radii (one per centre)", r.shape[0])
            )
        object.__setattr__(self, "sphere_radii", r)
        w = pts("wall_points")
        a = pts("wall_normals")
        if a.shape != w.shape:
            raise ShapeError(
                describe("wall_normals", f"shape {w.shape} (as wall_points)", f"shape {a.shape}")
            )

    @classmethod
    def from_law(cls, law: FlockingAlgorithm3) -> Obstacles:
        """The obstacles of a :class:`~l1coord.cooperative.FlockingAlgorithm3`."""
        return cls(law.sphere_centres, law.sphere_radii, law.wall_points, law.wall_normals)


def adjacency_edges(adjacency: ArrayLike) -> Callable[[np.ndarray], np.ndarray]:
    """``edges_fn`` of a fixed graph: the unordered pairs with ``a_ij > 0`` or ``a_ji > 0``."""
    A = np.asarray(adjacency, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ShapeError(describe("adjacency", "a square matrix", f"shape {A.shape}"))
    i, j = np.nonzero(np.triu((A + A.T) > 0, 1))
    pairs = np.stack([i, j], 1)
    return lambda q: pairs


def proximity_edges(radius: float) -> Callable[[np.ndarray], np.ndarray]:
    """``edges_fn`` of the disk graph: unordered pairs closer than ``radius`` (strict)."""
    radius = positive("radius", radius)

    def edges(q: np.ndarray) -> np.ndarray:
        from scipy.spatial import cKDTree

        pairs = cKDTree(q).query_pairs(radius, output_type="ndarray")
        if pairs.size:
            pairs = pairs[np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1) < radius]
        return pairs.reshape(-1, 2)

    return edges


def _edges_fn(adjacency, radius, edges_fn):
    given = [x is not None for x in (adjacency, radius, edges_fn)]
    if sum(given) > 1:
        raise ValidationError(
            describe("adjacency/radius/edges_fn", "at most one of them", "several")
        )
    if adjacency is not None:
        return adjacency_edges(adjacency)
    if radius is not None:
        return proximity_edges(radius)
    if edges_fn is not None and not callable(edges_fn):
        raise ParameterTypeError(
            describe("edges_fn", "a function positions -> (E, 2) pairs", type(edges_fn).__name__)
        )
    return edges_fn


def _draw_obstacles(ax, obstacles: Obstacles | None, span: float) -> None:
    if obstacles is None:
        return
    from matplotlib.patches import Circle

    for c, r in zip(obstacles.sphere_centres, obstacles.sphere_radii):
        ax.add_patch(Circle((c[0], c[1]), r, color=_OBSTACLE, alpha=0.5, lw=0))
    for y, a in zip(obstacles.wall_points, obstacles.wall_normals):
        t = np.array([-a[1], a[0]])  # direction along the wall in the plane
        pts = np.array([y[:2] - span * t, y[:2] + span * t])
        ax.plot(pts[:, 0], pts[:, 1], color=_OBSTACLE, lw=3)
        back = pts - 0.03 * span * a[:2]
        ax.fill(
            np.r_[pts[:, 0], back[::-1, 0]],
            np.r_[pts[:, 1], back[::-1, 1]],
            color=_OBSTACLE,
            alpha=0.3,
            lw=0,
        )


def _segments(q2: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    return np.stack([q2[pairs[:, 0]], q2[pairs[:, 1]]], 1) if len(pairs) else np.zeros((0, 2, 2))


def _limits(arrays: Sequence[np.ndarray], obstacles: Obstacles | None, pad: float = 0.08):
    pts = [a.reshape(-1, a.shape[-1])[:, :2] for a in arrays if a is not None and a.size]
    allp = np.concatenate(pts)
    lo, hi = allp.min(0), allp.max(0)
    span = float(max(hi - lo)) or 1.0
    mid = 0.5 * (lo + hi)
    half = 0.5 * span * (1 + 2 * pad)
    return (mid[0] - half, mid[0] + half), (mid[1] - half, mid[1] + half), span


def _check_traj(name: str, q, t=None) -> np.ndarray:
    q = as_array(name, q, ndim=3)
    if q.shape[2] < 2:
        raise ShapeError(describe(name, "positions (T, N, dim), dim >= 2", f"shape {q.shape}"))
    if t is not None and np.shape(t)[0] != q.shape[0]:
        raise ShapeError(describe(name, f"{np.shape(t)[0]} rows (as t)", f"shape {q.shape}"))
    return q


def plot_trajectories(
    path: str | os.PathLike,
    q: ArrayLike,
    *,
    leader: ArrayLike | None = None,
    obstacles: Obstacles | None = None,
    adjacency: ArrayLike | None = None,
    radius: float | None = None,
    edges_fn: Callable[[np.ndarray], np.ndarray] | None = None,
    title: str = "",
) -> pathlib.Path:
    """Paths of the agents in the ``(x, y)`` plane, written as PNG.

    Parameters
    ----------
    path : path-like
    q : (T, N, dim) array_like
        Positions at the recorded times.
    leader : (T, dim) array_like, optional
        Leader positions (drawn as a dashed red path).
    obstacles : Obstacles, optional
    adjacency, radius, edges_fn
        Graph whose edges are drawn at the final time (see the module docstring).
    title : str
    """
    q = _check_traj("q", q)
    lead = None if leader is None else as_array("leader", leader, ndim=2)
    fn = _edges_fn(adjacency, radius, edges_fn)
    fig, axes = new_figure(width=6.4, height=6.0)
    ax = axes[0, 0]
    xl, yl, span = _limits([q, lead], obstacles)
    _draw_obstacles(ax, obstacles, 2 * span)
    for i in range(q.shape[1]):
        ax.plot(q[:, i, 0], q[:, i, 1], color=_AGENT, lw=0.7, alpha=0.6)
    if fn is not None:
        from matplotlib.collections import LineCollection

        ax.add_collection(
            LineCollection(_segments(q[-1, :, :2], fn(q[-1])), colors="0.3", linewidths=0.6)
        )
    ax.plot(q[0, :, 0], q[0, :, 1], "o", mfc="none", mec=_AGENT, ms=4, label="start")
    ax.plot(q[-1, :, 0], q[-1, :, 1], "o", color=_AGENT, ms=4, label="end")
    if lead is not None:
        ax.plot(lead[:, 0], lead[:, 1], "--", color=_LEADER, lw=1.2, label="leader")
        ax.plot(lead[-1, 0], lead[-1, 1], "*", color=_LEADER, ms=11)
    ax.set_xlim(*xl)
    ax.set_ylim(*yl)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return save_figure(fig, path)


def plot_metrics(
    path: str | os.PathLike,
    t: ArrayLike,
    series: Mapping[str, np.ndarray],
    *,
    log: Sequence[str] = (),
    title: str = "",
) -> pathlib.Path:
    """Metrics against time, one panel per entry of ``series``, written as PNG.

    Parameters
    ----------
    path : path-like
    t : (T,) array_like
        Times [s].
    series : mapping of str to (T,) array_like
        Panel label -> values.
    log : sequence of str
        Labels drawn on a logarithmic axis (non-positive values are clipped).
    title : str
    """
    t = as_array("t", t, ndim=1)
    if not series:
        raise ValidationError(describe("series", "at least one metric", "none"))
    fig, axes = new_figure(len(series), 1, height=2.0)
    for ax, (name, vals) in zip(axes[:, 0], series.items()):
        v = as_array(name, vals, shape=t.shape, finite=False)
        if name in log:
            ax.semilogy(t, np.maximum(v, 1e-300))
        else:
            ax.plot(t, v)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title)
    return save_figure(fig, path)


def animate_network(
    path: str | os.PathLike,
    t: ArrayLike,
    q: ArrayLike,
    *,
    adjacency: ArrayLike | None = None,
    radius: float | None = None,
    edges_fn: Callable[[np.ndarray], np.ndarray] | None = None,
    leader: ArrayLike | None = None,
    obstacles: Obstacles | None = None,
    ghosts: ArrayLike | None = None,
    frames: int = 100,
    fps: float = 10.0,
    title: str = "",
    dpi: int = 80,
    size: float = 5.0,
    marker_size: float = 4.0,
) -> pathlib.Path:
    """GIF of a network: agents, graph edges, obstacles, leader, and faded ghosts.

    ``frames`` recorded times, evenly spaced over ``t``, are drawn (all of them if
    there are fewer) with matplotlib and written as a GIF, atomically (rendered
    to a temporary file, then renamed).  The axes, ticks and obstacles are drawn
    once; each frame redraws only what moves and the title
    (:func:`~l1coord.plotting.common.render_frames`), and all frames share one
    palette (:func:`~l1coord.plotting.common.write_gif`).  Each frame shows its time in the title,
    so no two frames are identical and the GIF has exactly that many frames.

    Parameters
    ----------
    path : path-like
        Output ``.gif``.
    t : (T,) array_like
        Recorded times [s].
    q : (T, N, dim) array_like
        Agent positions (the first two axes are drawn).
    adjacency, radius, edges_fn
        Graph edges, at most one (module docstring); ``radius`` and ``edges_fn``
        are evaluated on the drawn positions of each frame.
    leader : (T, dim) array_like, optional
        Virtual leader positions.
    obstacles : Obstacles, optional
    ghosts : (T, N, dim) array_like, optional
        A second set of positions drawn faded under the agents (e.g. the ideal
        agents that real agents track), joined to their agent by a thin line.
    frames : int
        Number of frames, ``>= 1``.
    fps : float
        Frames per second, ``> 0``.
    title : str
    dpi : int
    size : float
        Figure side [inches]; the GIF is ``size * dpi`` pixels square.
    marker_size : float
        Size of the agents' (and ghosts') dots [points], ``> 0``; small for large groups.

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.collections import LineCollection

    t = as_array("t", t, ndim=1)
    q = _check_traj("q", q, t)
    lead = None if leader is None else as_array("leader", leader, shape=(t.shape[0], q.shape[2]))
    gh = None if ghosts is None else as_array("ghosts", ghosts, shape=q.shape)
    frames = positive_int("frames", frames)
    fps = positive("fps", fps)
    marker_size = positive("marker_size", marker_size)
    fn = _edges_fn(adjacency, radius, edges_fn)
    idx = np.unique(np.round(np.linspace(0, t.shape[0] - 1, min(frames, t.shape[0]))).astype(int))

    fig, axes = new_figure(width=size, height=size)
    ax = axes[0, 0]
    xl, yl, span = _limits([q, lead, gh], obstacles)
    _draw_obstacles(ax, obstacles, 2 * span)
    ax.set_xlim(*xl)
    ax.set_ylim(*yl)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    edges = LineCollection(np.zeros((0, 2, 2)), colors="0.35", linewidths=0.6)
    ax.add_collection(edges)
    links = None
    ghost_dots = None
    if gh is not None:
        links = LineCollection(np.zeros((0, 2, 2)), colors=_GHOST, linewidths=0.5)
        ax.add_collection(links)
        (ghost_dots,) = ax.plot([], [], "o", color=_GHOST, ms=marker_size, alpha=0.8)
    # small dots without their edge line (which would double their size)
    (dots,) = ax.plot([], [], "o", color=_AGENT, ms=marker_size, mew=0 if marker_size < 4 else None)
    lead_dot = lead_path = None
    if lead is not None:
        (lead_path,) = ax.plot([], [], "--", color=_LEADER, lw=0.8, alpha=0.6)
        (lead_dot,) = ax.plot([], [], "*", color=_LEADER, ms=11)
    head = ax.set_title("")
    moving = [a for a in (edges, links, ghost_dots, dots, lead_path, lead_dot) if a is not None]

    def draw(k: int) -> None:
        qk = q[k]
        dots.set_data(qk[:, 0], qk[:, 1])
        if fn is not None:
            edges.set_segments(_segments(qk[:, :2], np.asarray(fn(qk), dtype=int).reshape(-1, 2)))
        if gh is not None:
            ghost_dots.set_data(gh[k, :, 0], gh[k, :, 1])
            links.set_segments(np.stack([gh[k, :, :2], qk[:, :2]], 1))
        if lead is not None:
            lead_path.set_data(lead[: k + 1, 0], lead[: k + 1, 1])
            lead_dot.set_data([lead[k, 0]], [lead[k, 1]])
        head.set_text(f"{title}  t = {t[k]:.2f} s" if title else f"t = {t[k]:.2f} s")

    images = render_frames(fig, [*moving, head], draw, [int(k) for k in idx], dpi=dpi)
    return atomic_write(path, lambda tmp: write_gif(tmp, images, fps))
