"""Shared plotting helpers."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ShapeError, ValidationError, describe
from ..sim.result import atomic_write

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.figure import Figure

__all__ = ["save_figure", "new_figure", "render_frames", "write_gif"]


def new_figure(
    nrows: int = 1, ncols: int = 1, *, width: float = 6.4, height: float = 3.6
) -> tuple[Figure, np.ndarray]:
    """A matplotlib figure that does not touch any GUI backend."""
    from matplotlib.figure import Figure

    fig = Figure(
        figsize=(width * ncols if ncols > 1 else width, height * nrows), layout="constrained"
    )
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: int = 110) -> pathlib.Path:
    """Save ``fig`` as PNG atomically."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))


def render_frames(
    fig: Figure,
    artists: Sequence[Artist],
    update: Callable[[int], None],
    keys: Sequence[int],
    *,
    dpi: float,
) -> list[np.ndarray]:
    """Render one image per key, redrawing only ``artists`` (blitting).

    Everything of ``fig`` but ``artists`` is drawn with the layout of the
    first frame (``update(keys[0])`` is called first, so a layout engine sizes
    the title and labels of a real frame; drawn again until the axes stop
    moving) and kept as a background; for each key, ``update(key)`` sets the artists' data, the
    background is restored and ``artists`` are drawn over it in z-order.
    The layout is not recomputed per frame, so frames whose moving text grows
    keep the first frame's axes; the moving artists are drawn over everything
    else (a full draw would put the axes' spines over them).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    artists : sequence of matplotlib artists
        The artists that change between frames (marked animated here).
    update : callable
        ``update(key)`` moves the artists to frame ``key``.
    keys : sequence of int
    dpi : float
        Resolution of the images [dots per inch].

    Returns
    -------
    list of (H, W, 3) uint8 ndarray
        The RGB images, one per key.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    for a in artists:
        a.set_animated(True)
    order = sorted(artists, key=lambda a: a.get_zorder())  # stable: insertion order on ties
    if len(keys):
        update(keys[0])
    canvas.draw()
    for _ in range(4):  # a layout engine may move the axes again on the next draw
        before = [ax.get_position().bounds for ax in fig.axes]
        canvas.draw()
        if [ax.get_position().bounds for ax in fig.axes] == before:
            break
    background = canvas.copy_from_bbox(fig.bbox)
    renderer = canvas.get_renderer()
    images = []
    for key in keys:
        update(key)
        canvas.restore_region(background)
        for a in order:
            a.draw(renderer)
        images.append(np.array(canvas.buffer_rgba())[..., :3])
    return images


def _pack(rgb: np.ndarray) -> np.ndarray:
    """24-bit integers ``0xRRGGBB`` of an ``(..., 3)`` uint8 array."""
    rgb = rgb.astype(np.uint32)
    return (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]


def _to_palette(rgb: np.ndarray, lut: np.ndarray, palette: np.ndarray) -> np.ndarray:
    """Indices into ``palette`` of the nearest colour of every pixel (exact where present).

    ``lut`` maps a packed colour to its palette index, ``-1`` where not known
    yet; colours looked up here are added to it.
    """
    packed = _pack(rgb).ravel()
    idx = lut[packed]
    miss = idx < 0
    if miss.any():
        colours, inverse = np.unique(packed[miss], return_inverse=True)
        c = np.stack([(colours >> 16) & 255, (colours >> 8) & 255, colours & 255], 1)
        d = ((c[:, None, :].astype(np.int32) - palette[None].astype(np.int32)) ** 2).sum(-1)
        nearest = d.argmin(axis=1).astype(lut.dtype)
        lut[colours] = nearest
        idx[miss] = nearest[inverse]
    return idx.astype(np.uint8).reshape(rgb.shape[:2])


def write_gif(
    path: str | os.PathLike, images: Sequence[np.ndarray], fps: float, *, palette_from: int = 8
) -> None:
    """Write RGB images as a looping GIF with one palette for all frames.

    The palette holds the 256 most frequent colours of ``palette_from`` images
    evenly spaced over the sequence (all of their colours when there are no
    more than 256: figures of a few flat colours, antialiased, have few); every
    pixel keeps its exact colour when the palette has it and takes the nearest
    (Euclidean in RGB) otherwise, without dithering.  Pillow stores every frame
    after the first as the rectangle where it differs from the previous one,
    and merges identical consecutive frames into one (their durations added).

    Parameters
    ----------
    path : path-like
        Output file (written in place; wrap in
        :func:`~l1coord.sim.result.atomic_write` for an atomic write).
    images : sequence of (H, W, 3) uint8 ndarray
        At least one image, all of the same shape.
    fps : float
        Frames per second (each frame lasts ``round(1000 / fps)`` ms).
    palette_from : int
        Number of images the palette is taken from.
    """
    from PIL import Image

    if not len(images):
        raise ValidationError(describe("images", "at least one image", "none"))
    shape = images[0].shape
    if len(shape) != 3 or shape[2] != 3 or any(im.shape != shape for im in images):
        raise ShapeError(
            describe("images", "RGB images (H, W, 3) of one shape", f"first of shape {shape}")
        )
    pick = np.unique(np.linspace(0, len(images) - 1, max(1, palette_from)).round().astype(int))
    colours, counts = np.unique(
        np.concatenate([_pack(images[i]).ravel() for i in pick]), return_counts=True
    )
    packed_palette = np.sort(colours[np.argsort(-counts, kind="stable")[:256]])
    palette = np.stack(
        [(packed_palette >> 16) & 255, (packed_palette >> 8) & 255, packed_palette & 255], 1
    ).astype(np.uint8)
    flat = palette.ravel().tolist()
    lut = np.full(1 << 24, -1, dtype=np.int16)  # packed colour -> palette index
    lut[packed_palette] = np.arange(packed_palette.size)
    frames = []
    for im in images:
        frame = Image.fromarray(_to_palette(im, lut, palette), "L").convert("P")
        frame.putpalette(flat)
        frames.append(frame)
    with open(path, "wb") as fh:
        frames[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=round(1000 / fps),
            loop=0,
        )
