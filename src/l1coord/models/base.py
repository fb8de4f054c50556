"""Plant descriptions: the abstract interface and plants from user functions.

A plant is ``x' = f(t, x, u, p)`` with a measured output ``y``, a parameter
vector ``p`` (float64) and an initial state.  Library plants are frozen
dataclasses with typed parameter fields; :class:`Plant` wraps a user's plain
Python functions.
"""

from __future__ import annotations

import abc
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import final

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_vector, positive_int
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..sim.codegen import Kernel

__all__ = [
    "AbstractPlant",
    "Plant",
    "SelectedOutputPlant",
    "no_exact_stepper",
    "output_selector_source",
    "selected_output_kernel",
]


class AbstractPlant(abc.ABC):
    """What the engine needs of a plant; every method is abstract but :meth:`derivative`
    (final).

    Attributes every concrete plant has: ``n_states``, ``n_inputs``,
    ``n_outputs``, ``params`` (float64 vector ``p``), ``x0`` (initial state),
    ``output_index`` (tuple of state indices, or ``None`` when
    :meth:`output_kernel` computes the output) and ``name``.  A plant whose output is
    a selection of its states returns :func:`selected_output_kernel` from
    :meth:`output_kernel`; one without an exact stepper returns ``None`` from
    :meth:`exact_step_kernel` and raises :func:`no_exact_stepper` from
    :meth:`exact_step_params`; :class:`SelectedOutputPlant` is both.
    """

    @abc.abstractmethod
    def derivative_kernel(self) -> Kernel:
        """Kernel ``f(t, x, u, p, dx)``."""

    @abc.abstractmethod
    def output_kernel(self) -> Kernel:
        """Kernel ``g(t, x, p, y)``."""

    @abc.abstractmethod
    def exact_step_kernel(self) -> Kernel | None:
        """Kernel ``step(t, x, u, p, h, xnew)`` for exactly discretised plants, else ``None``."""

    @abc.abstractmethod
    def exact_step_params(self, h: float) -> np.ndarray:
        """Parameter vector of :meth:`exact_step_kernel` for the step ``h``."""

    @final
    def derivative(self, t: float, x: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Evaluate ``f`` in plain Python (for checks and plots)."""
        kern = self.derivative_kernel()
        func = kern.python_function()
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if kern.returns is None:
            dx = np.zeros(self.n_states)
            func(float(t), x, u, self.params, dx)
            return dx
        return np.asarray(func(float(t), x, u, self.params), dtype=float)


class SelectedOutputPlant(AbstractPlant):
    """A plant that measures the states ``output_index`` and has no exact stepper: it
    implements ``derivative_kernel``; the rest of the protocol is final."""

    @final
    def output_kernel(self) -> Kernel:
        """The output ``y = x[output_index]``."""
        return selected_output_kernel(self.output_index)

    @final
    def exact_step_kernel(self) -> None:
        """None: no exact stepper."""
        return None

    @final
    def exact_step_params(self, h: float) -> np.ndarray:
        """Raises: no exact stepper (``method='exact'`` is refused)."""
        raise no_exact_stepper(self)


def selected_output_kernel(index: tuple[int, ...]) -> Kernel:
    """The output kernel ``g(t, x, p, y)`` that copies ``x[index]`` into ``y``."""
    return Kernel(source=output_selector_source(index), role="output map")


def no_exact_stepper(plant: AbstractPlant) -> ValidationError:
    """The error :meth:`AbstractPlant.exact_step_params` raises for a plant without an
    exact stepper (``method='exact'`` asked of it)."""
    return ValidationError(
        describe(
            "method",
            f"'rk4' or 'euler' for this plant ({type(plant).__name__} has no exact stepper)",
            "exact",
        )
    )


def output_selector_source(index: tuple[int, ...]) -> str:
    """Source of an output kernel ``g(t, x, p, y)`` that copies ``x[index]`` into ``y``."""
    body = "\n".join(f"    y[{j}] = x[{i}]" for j, i in enumerate(index)) or "    pass"
    return f"def select_output(t, x, p, y):\n{body}\n"


def _arity(func: Callable, name: str) -> int:
    try:
        sig = inspect.signature(getattr(func, "py_func", func))
    except (TypeError, ValueError):
        raise ParameterTypeError(describe(name, "a Python function", func)) from None
    params = [
        q for q in sig.parameters.values() if q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD)
    ]
    if any(q.kind in (q.VAR_POSITIONAL, q.VAR_KEYWORD) for q in sig.parameters.values()):
        raise ParameterTypeError(describe(name, "a function with explicit arguments", sig))
    return len(params)


@dataclass(frozen=True, eq=False)
class Plant(AbstractPlant):
    """A plant given by the user's functions.

    Parameters
    ----------
    f : callable
        ``f(t, x, u, p)`` returning ``x'`` as an array, or the faster in-place
        form ``f(t, x, u, p, dx)`` writing ``x'`` into ``dx``.  Write it with
        NumPy and ``math`` on scalars and arrays; the library compiles it with
        Numba (other functions it calls must be ``numba.njit`` functions).
    n_states, n_inputs : int
        Sizes of ``x`` and ``u``.
    output : tuple of int or callable
        Indices of the measured output in ``x`` (e.g. ``(0, 1)``), or
        ``g(t, x, p)`` returning ``y`` (or in place, ``g(t, x, p, y)``) with
        ``n_outputs`` given.
    params : array_like, optional
        Parameter vector ``p`` (float64), empty by default.
    x0 : array_like, optional
        Initial state, zero by default.
    n_outputs : int, optional
        Required when ``output`` is a function.
    name : str
        Used in messages and outputs.
    """

    f: Callable
    n_states: int
    n_inputs: int
    output: tuple[int, ...] | Callable
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x0: np.ndarray | None = None
    n_outputs: int | None = None
    name: str = "plant"

    def __post_init__(self):
        n = positive_int("n_states", self.n_states)
        object.__setattr__(self, "n_states", n)
        object.__setattr__(self, "n_inputs", positive_int("n_inputs", self.n_inputs))
        if not callable(self.f):
            raise ParameterTypeError(describe("f", "a function f(t, x, u, p[, dx])", self.f))
        ar = _arity(self.f, "f")
        if ar not in (4, 5):
            raise ParameterTypeError(
                describe("f", "a function of (t, x, u, p) or (t, x, u, p, dx)", f"{ar} arguments")
            )
        object.__setattr__(self, "params", as_vector("params", self.params))
        x0 = np.zeros(n) if self.x0 is None else self.x0
        object.__setattr__(self, "x0", as_vector("x0", x0, n))
        if callable(self.output):
            ga = _arity(self.output, "output")
            if ga not in (3, 4):
                raise ParameterTypeError(
                    describe("output", "g(t, x, p) or g(t, x, p, y)", f"{ga} arguments")
                )
            if self.n_outputs is None:
                raise ValidationError(
                    describe("n_outputs", "the size of y when output is a function", None)
                )
            object.__setattr__(self, "n_outputs", positive_int("n_outputs", self.n_outputs))
        else:
            try:
                idx = tuple(int(i) for i in self.output)
            except TypeError:
                raise ParameterTypeError(
                    describe("output", "a tuple of state indices or a function", self.output)
                ) from None
            if not idx or any(i < 0 or i >= n for i in idx):
                raise ShapeError(describe("output", f"indices in 0..{n - 1}", self.output))
            object.__setattr__(self, "output", idx)
            if self.n_outputs is not None and self.n_outputs != len(idx):
                raise ShapeError(
                    describe(
                        "n_outputs", f"{len(idx)} (the number of output indices)", self.n_outputs
                    )
                )
            object.__setattr__(self, "n_outputs", len(idx))

    @property
    def output_index(self) -> tuple[int, ...] | None:
        return None if callable(self.output) else self.output

    def derivative_kernel(self) -> Kernel:
        ar = _arity(self.f, "f")
        return Kernel(
            self.f, returns=4 if ar == 4 else None, role="plant function", size=self.n_states
        )

    def output_kernel(self) -> Kernel:
        if not callable(self.output):
            return selected_output_kernel(self.output)
        ar = _arity(self.output, "output")
        return Kernel(
            self.output, returns=3 if ar == 3 else None, role="output function", size=self.n_outputs
        )

    def exact_step_kernel(self) -> None:
        return None

    def exact_step_params(self, h: float) -> np.ndarray:
        raise no_exact_stepper(self)
