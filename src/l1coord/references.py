"""Reference signals ``r(t)`` as frozen descriptions with kernels.

A reference kernel ``r(t, pr, out)`` writes the reference vector at time ``t``.
"""

from __future__ import annotations

import abc
import math
import numbers
from dataclasses import dataclass

import numpy as np

from ._validate import as_vector
from .errors import ShapeError, ValidationError, describe
from .sim.codegen import Kernel

__all__ = ["AbstractReference", "Sinusoid", "Constant", "sinusoid_kernel", "constant_kernel"]


class AbstractReference(abc.ABC):
    """A reference of ``size`` channels: :meth:`kernel` and :meth:`pack`."""

    size: int

    @abc.abstractmethod
    def kernel(self) -> Kernel:
        """Kernel ``r(t, pr, out)``."""

    @abc.abstractmethod
    def pack(self) -> np.ndarray:
        """Parameter vector ``pr``."""

    def __call__(self, t) -> np.ndarray:
        """Evaluate in plain Python at the times ``t``; shape ``(len(t), size)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((t.size, self.size))
        func = self.kernel().func
        pr = self.pack()
        for i, ti in enumerate(t):
            func(float(ti), pr, out[i])
        return out


def sinusoid_kernel(t, pr, out):
    """``out_i = a_i sin(w_i t + phase_i) + offset_i``; ``pr = (a, w, phase, offset)``."""
    m = out.shape[0]
    for i in range(m):
        out[i] = pr[i] * math.sin(pr[m + i] * t + pr[2 * m + i]) + pr[3 * m + i]


def constant_kernel(t, pr, out):
    """``out = pr``."""
    for i in range(out.shape[0]):
        out[i] = pr[i]


def _per_channel(name: str, value, m: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(m, float(arr[0]))
    return as_vector(name, arr, m)


@dataclass(frozen=True, eq=False)
class Sinusoid(AbstractReference):
    """``r_i(t) = amplitude_i sin(frequency_i t + phase_i) + offset_i`` per channel.

    ``kind="sine"`` (phase 0) or ``"cosine"`` (phase pi/2) set the default phase;
    an explicit ``phase`` is added to it.  Frequencies in rad/s.
    """

    size: int = 2
    amplitude: float | tuple = 1.0
    frequency: float | tuple = 1.0
    phase: float | tuple = 0.0
    offset: float | tuple = 0.0
    kind: str = "sine"

    def __post_init__(self):
        if (
            isinstance(self.size, bool)
            or not isinstance(self.size, numbers.Integral)
            or self.size < 1
        ):
            raise ShapeError(describe("size", "a positive integer", self.size))
        object.__setattr__(self, "size", int(self.size))
        if self.kind not in ("sine", "cosine"):
            raise ValidationError(describe("kind", "'sine' or 'cosine'", self.kind))
        for key in ("amplitude", "frequency", "phase", "offset"):
            object.__setattr__(self, key, _per_channel(key, getattr(self, key), self.size))

    def pack(self) -> np.ndarray:
        base = 0.0 if self.kind == "sine" else 0.5 * math.pi
        return np.concatenate([self.amplitude, self.frequency, self.phase + base, self.offset])

    def kernel(self) -> Kernel:
        return Kernel(sinusoid_kernel, role="reference")


@dataclass(frozen=True, eq=False)
class Constant(AbstractReference):
    """A constant reference ``r(t) = value``."""

    value: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "value", as_vector("value", self.value))

    @property
    def size(self) -> int:
        return self.value.size

    def pack(self) -> np.ndarray:
        return self.value.copy()

    def kernel(self) -> Kernel:
        return Kernel(constant_kernel, role="reference")
