"""Plant and agent models."""

from .base import AbstractPlant, Plant
from .ch2 import Ch2MimoPlant
from .linear import LinearPlant

__all__ = ["AbstractPlant", "Plant", "Ch2MimoPlant", "LinearPlant"]
