"""Figures and animations (matplotlib, Agg backend, written atomically)."""

from .common import save_figure

__all__ = ["save_figure"]
