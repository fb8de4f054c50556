"""The controller protocol of the compiled engine, as an abstract base class.

A controller runs in the single-plant loop (:func:`l1coord.sim.simulate`) and in the
network loop of the chapter-5 framework (:func:`l1coord.framework.simulate_framework`)
through four kernels (docs/kernels.md)::

    ctrl_init(t, y, ref, pc, cs)          # once, at t = 0
    ctrl_sample(t, y, ref, pc, cs)        # every T_s
    ctrl_control(t, y, ref, pc, cs, u)    # every step h: writes the input u
    ctrl_advance(t, y, ref, u, pc, cs)    # every step h: advances cs over [t, t + h]

``pc`` is the parameter array of :meth:`AbstractController.pack` and ``cs`` the
controller state of :attr:`AbstractController.n_state` values; the library controllers
declare both with a :class:`l1coord.sim.layout.Layout`.  Besides the members below a
controller has the attribute ``T_s``: the sample period (an integer multiple of the
integration step), or ``None`` for a controller that samples nothing (accepted by the
framework loop only).
"""

from __future__ import annotations

import abc
from typing import final

import numpy as np

from .codegen import Kernel
from .layout import BoundLayout

__all__ = ["AbstractController", "LayoutController"]


class AbstractController(abc.ABC):
    """What the engine needs of a controller; every member is abstract."""

    @property
    @abc.abstractmethod
    def n_inputs(self) -> int:
        """Size of the plant input ``u`` the controller writes."""

    @property
    @abc.abstractmethod
    def n_ref(self) -> int:
        """Size of the reference input ``ref``."""

    @property
    @abc.abstractmethod
    def n_state(self) -> int:
        """Size of the controller state ``cs``."""

    @abc.abstractmethod
    def kernels(self) -> dict[str, Kernel]:
        """The kernels by alias: ``ctrl_init``, ``ctrl_sample``, ``ctrl_control``,
        ``ctrl_advance`` and the helpers they call."""

    @abc.abstractmethod
    def pack(self, h: float) -> np.ndarray:
        """The float64 parameter array ``pc`` for the integration step ``h``."""

    @abc.abstractmethod
    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        """Recorded parts of ``cs``: name -> (start, stop, dimension name)."""


class LayoutController(AbstractController):
    """A controller whose parameter and state arrays a :class:`~l1coord.sim.layout.Layout`
    declares: ``n_state`` and ``state_layout()`` follow from :meth:`layout` (final)."""

    @abc.abstractmethod
    def layout(self) -> BoundLayout:
        """The controller's layout, bound to the sizes of this design."""

    @final
    @property
    def n_state(self) -> int:
        """Size of the controller state ``cs``: the layout's."""
        return self.layout().n_state

    @final
    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        """Recorded parts of ``cs``: the layout's recorded state blocks."""
        return self.layout().state_layout()
