"""Shared plotting helpers."""

from __future__ import annotations

import os
import pathlib
from typing import TYPE_CHECKING

import numpy as np

from ..sim.result import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["save_figure", "new_figure"]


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
