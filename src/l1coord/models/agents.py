"""Uncertain agent models for the chapter-5 framework (section 5.1, multi-agent dynamics).

An agent moves in ``R^dim`` (``dim`` 2 or 3).  Its state is ``x = (q, v, z)``:
position ``q`` with known kinematics ``q' = v``, velocity ``v`` with uncertain,
possibly non-affine dynamics, and unmeasured internal states ``z``.  The output
the tracker uses is ``y = v``.  Every model's uncertain dynamics are bounded
uniformly in the position ``q`` (chapter 2's class needs it: ``q`` is an
unbounded integrator), so ``q`` enters only through bounded terms such as
``sin(q)``.

Each model states a **nominal model** ``v' = A_nom v + B_nom u`` (what a designer
would identify near rest), used by the nominal baseline and as the L1 tracker's
input matrix ``B_m``.

:func:`heterogeneous` draws a group of agents with random parameters from a
seeded generator.
"""

from __future__ import annotations

import abc
import math
import numbers
from dataclasses import dataclass, field, fields, replace
from typing import final

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_vector, finite_float, positive, positive_int
from ..errors import ParameterTypeError, ValidationError, describe
from ..sim.codegen import Kernel
from .base import SelectedOutputPlant

__all__ = [
    "AbstractAgent",
    "NonAffineAgent",
    "VaryingGainAgent",
    "InternalDynamicsAgent",
    "UserAgent",
    "heterogeneous",
    "nonaffine_agent_f",
    "varying_gain_agent_f",
    "internal_agent_f",
]


class AbstractAgent(SelectedOutputPlant):
    """An agent ``x = (q, v, z)``, ``q' = v``, output ``y = v``.

    Concrete agents have ``dim``, ``n_internal``, ``params`` and ``affine`` (True when
    the velocity dynamics are affine in ``u``, so MRAC is defined), and implement
    ``derivative_kernel`` and :meth:`nominal_model`; the rest of the plant
    protocol follows from the state's layout (final).
    """

    dim: int
    n_internal: int
    affine: bool

    @final
    @property
    def n_states(self) -> int:
        return 2 * self.dim + self.n_internal

    @final
    @property
    def n_inputs(self) -> int:
        return self.dim

    @final
    @property
    def n_outputs(self) -> int:
        return self.dim

    @final
    @property
    def output_index(self) -> tuple[int, ...]:
        return tuple(range(self.dim, 2 * self.dim))

    @final
    @property
    def x0(self) -> np.ndarray:
        return np.zeros(self.n_states)

    @abc.abstractmethod
    def nominal_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A_nom, B_nom)`` of the stated nominal velocity model ``v' = A_nom v + B_nom u``."""

    @final
    def initial_state(
        self, q0: ArrayLike, v0: ArrayLike, z0: ArrayLike | None = None
    ) -> np.ndarray:
        """``x(0) = (q0, v0, z0)``; ``z0`` zero by default."""
        q0 = as_vector("q0", q0, self.dim)
        v0 = as_vector("v0", v0, self.dim)
        z0 = np.zeros(self.n_internal) if z0 is None else as_vector("z0", z0, self.n_internal)
        return np.concatenate([q0, v0, z0])


def _dim(value) -> int:
    d = positive_int("dim", value)
    if d not in (1, 2, 3):
        raise ValidationError(describe("dim", "1, 2 or 3", value))
    return d


def nonaffine_agent_f(t, x, u, p, dx):
    """Chapter-2 non-affine form per axis ``k``::

        q_k' = v_k
        v_k' = -a tanh(v_k / 2) + (b + cos(v_k u_k)) u_k + c + e sin(q_k) + g tanh(z_k)
        z_k' = (-2 + sin(v_k z_k)) z_k + tanh(v_k u_k)

    ``p = (dim, a, b, c, e, g)``.
    """
    d = int(p[0])
    for k in range(d):
        q = x[k]
        v = x[d + k]
        z = x[2 * d + k]
        uk = u[k]
        dx[k] = v
        dx[d + k] = (
            -p[1] * math.tanh(0.5 * v)
            + (p[2] + math.cos(v * uk)) * uk
            + p[3]
            + p[4] * math.sin(q)
            + p[5] * math.tanh(z)
        )
        dx[2 * d + k] = (-2.0 + math.sin(v * z)) * z + math.tanh(v * uk)


def varying_gain_agent_f(t, x, u, p, dx):
    """Unknown time-varying input gain with drag and a state-dependent disturbance::

        q_k' = v_k
        v_k' = g0 (1 + g1 sin(w t + phase)) u_k - c_d v_k |v_k| + d_0 sin(q_k) cos(v_k) + d_1

    ``p = (dim, g0, g1, w, phase, c_d, d_0, d_1)``.
    """
    d = int(p[0])
    gain = p[1] * (1.0 + p[2] * math.sin(p[3] * t + p[4]))
    for k in range(d):
        q = x[k]
        v = x[d + k]
        dx[k] = v
        dx[d + k] = gain * u[k] - p[5] * v * abs(v) + p[6] * math.sin(q) * math.cos(v) + p[7]


def internal_agent_f(t, x, u, p, dx):
    """Velocity dynamics driven by unmeasured BIBO internal dynamics::

        q_k' = v_k
        v_k' = -a v_k + b (1 + c tanh(z_k)) u_k + e z_k
        z_k' = -l z_k + v_k + 0.2 sin(q_k)

    ``p = (dim, a, b, c, e, l)``, ``l > 0`` (so ``z`` is BIBO in ``v``).
    """
    d = int(p[0])
    for k in range(d):
        q = x[k]
        v = x[d + k]
        z = x[2 * d + k]
        dx[k] = v
        dx[d + k] = -p[1] * v + p[2] * (1.0 + p[3] * math.tanh(z)) * u[k] + p[4] * z
        dx[2 * d + k] = -p[5] * z + v + 0.2 * math.sin(q)


@dataclass(frozen=True, eq=False)
class NonAffineAgent(AbstractAgent):
    """Chapter-2 non-affine agent (see :func:`nonaffine_agent_f`); not affine in ``u``.

    Nominal model: ``v' = -(a/4) v + b u`` (the linearisation at rest, with the
    input gain ``b`` of the ``u`` term's average ``b + cos(.)`` minus its unknown
    cosine part).
    """

    dim: int = 2
    a: float = 1.0
    b: float = 5.0
    c: float = 0.1
    e: float = 0.2
    g: float = 0.2
    name: str = "non-affine agent"
    affine = False

    def __post_init__(self):
        object.__setattr__(self, "dim", _dim(self.dim))
        for key in ("a", "c", "e", "g"):
            object.__setattr__(self, key, finite_float(key, getattr(self, key)))
        object.__setattr__(self, "b", positive("b", self.b))

    @property
    def n_internal(self) -> int:
        return self.dim

    @property
    def params(self) -> np.ndarray:
        return np.array([self.dim, self.a, self.b, self.c, self.e, self.g], dtype=float)

    def derivative_kernel(self) -> Kernel:
        return Kernel(nonaffine_agent_f, role="agent dynamics")

    def nominal_model(self) -> tuple[np.ndarray, np.ndarray]:
        eye = np.eye(self.dim)
        return -0.25 * self.a * eye, self.b * eye


@dataclass(frozen=True, eq=False)
class VaryingGainAgent(AbstractAgent):
    """Affine agent with an unknown, time-varying input gain, quadratic drag and a
    state-dependent disturbance (see :func:`varying_gain_agent_f`).

    Nominal model: ``v' = g0 u`` (gain at its mean, no drag, no disturbance).
    """

    dim: int = 2
    g0: float = 1.0
    g1: float = 0.3
    omega: float = 0.5
    phase: float = 0.0
    drag: float = 0.3
    d0: float = 0.3
    d1: float = 0.05
    name: str = "varying-gain agent"
    affine = True
    n_internal = 0

    def __post_init__(self):
        object.__setattr__(self, "dim", _dim(self.dim))
        object.__setattr__(self, "g0", positive("g0", self.g0))
        g1 = finite_float("g1", self.g1)
        if not 0 <= g1 < 1:
            raise ValidationError(
                describe("g1", "a gain variation in [0, 1) (the gain keeps its sign)", self.g1)
            )
        object.__setattr__(self, "g1", g1)
        for key in ("omega", "phase", "drag", "d0", "d1"):
            object.__setattr__(self, key, finite_float(key, getattr(self, key)))
        if self.drag < 0:
            raise ValidationError(describe("drag", "a non-negative drag coefficient", self.drag))

    @property
    def params(self) -> np.ndarray:
        return np.array(
            [self.dim, self.g0, self.g1, self.omega, self.phase, self.drag, self.d0, self.d1],
            dtype=float,
        )

    def derivative_kernel(self) -> Kernel:
        return Kernel(varying_gain_agent_f, role="agent dynamics")

    def nominal_model(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((self.dim, self.dim)), self.g0 * np.eye(self.dim)


@dataclass(frozen=True, eq=False)
class InternalDynamicsAgent(AbstractAgent):
    """Affine agent whose velocity is driven by unmeasured BIBO internal states
    (see :func:`internal_agent_f`).

    Nominal model: ``v' = -a v + b u`` (the internal states ignored).
    """

    dim: int = 2
    a: float = 1.0
    b: float = 2.0
    c: float = 0.3
    e: float = 0.5
    lam: float = 2.0
    name: str = "internal-dynamics agent"
    affine = True

    def __post_init__(self):
        object.__setattr__(self, "dim", _dim(self.dim))
        for key in ("a", "c", "e"):
            object.__setattr__(self, key, finite_float(key, getattr(self, key)))
        object.__setattr__(self, "b", positive("b", self.b))
        object.__setattr__(self, "lam", positive("lam", self.lam))
        if abs(self.c) >= 1:
            raise ValidationError(describe("c", "|c| < 1 (the input gain keeps its sign)", self.c))

    @property
    def n_internal(self) -> int:
        return self.dim

    @property
    def params(self) -> np.ndarray:
        return np.array([self.dim, self.a, self.b, self.c, self.e, self.lam], dtype=float)

    def derivative_kernel(self) -> Kernel:
        return Kernel(internal_agent_f, role="agent dynamics")

    def nominal_model(self) -> tuple[np.ndarray, np.ndarray]:
        eye = np.eye(self.dim)
        return -self.a * eye, self.b * eye


@dataclass(frozen=True, eq=False)
class UserAgent(AbstractAgent):
    """An agent from the user's own plain Python functions.

    Parameters
    ----------
    f : callable
        ``f(t, x, u, p)`` returning ``x'`` for the whole state ``x = (q, v, z)``
        (or in place ``f(t, x, u, p, dx)``); it must set ``q' = v``.
    dim, n_internal : int
    params : array_like
    nominal : (A_nom, B_nom)
        The stated nominal velocity model.
    affine : bool
        Whether the velocity dynamics are affine in ``u``.
    """

    f: object = None
    dim: int = 2
    n_internal: int = 0
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    nominal: tuple = None
    affine: bool = False
    name: str = "user agent"

    def __post_init__(self):
        if not callable(self.f):
            raise ParameterTypeError(describe("f", "a function f(t, x, u, p[, dx])", self.f))
        object.__setattr__(self, "dim", _dim(self.dim))
        if (
            isinstance(self.n_internal, bool)
            or not isinstance(self.n_internal, numbers.Integral)
            or self.n_internal < 0
        ):
            raise ValidationError(describe("n_internal", "a non-negative integer", self.n_internal))
        object.__setattr__(self, "n_internal", int(self.n_internal))
        object.__setattr__(self, "params", as_vector("params", self.params))
        if self.nominal is None:
            raise ValidationError(describe("nominal", "the nominal model (A_nom, B_nom)", None))
        A, B = (np.asarray(m, dtype=float) for m in self.nominal)
        if A.shape != (self.dim, self.dim) or B.shape != (self.dim, self.dim):
            raise ValidationError(
                describe("nominal", f"two {self.dim}x{self.dim} matrices", (A.shape, B.shape))
            )
        object.__setattr__(self, "nominal", (A, B))

    def derivative_kernel(self) -> Kernel:
        from .base import _arity

        ar = _arity(self.f, "f")
        return Kernel(
            self.f, returns=4 if ar == 4 else None, role="agent function", size=self.n_states
        )

    def nominal_model(self) -> tuple[np.ndarray, np.ndarray]:
        return self.nominal


def heterogeneous(
    model: AbstractAgent, n: int, *, seed: int, spread: float = 0.2
) -> list[AbstractAgent]:
    """``n`` agents of ``model``'s kind with every float parameter scaled by an
    independent factor drawn uniformly from ``[1 - spread, 1 + spread]``.

    Drawn from ``numpy.random.default_rng(numpy.random.SeedSequence(seed))``, so a
    seed gives the same group every time.  Constraints of the model are kept
    by re-drawing (at most 100 times) a parameter set the model refuses.
    """
    n = positive_int("n", n)
    if not isinstance(model, AbstractAgent):
        raise ParameterTypeError(describe("model", "an l1coord agent model", model))
    spread = finite_float("spread", spread)
    if not 0 <= spread < 1:
        raise ValidationError(describe("spread", "a value in [0, 1)", spread))
    rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
    keys = [
        f.name
        for f in fields(model)
        if f.name not in ("dim", "name", "phase") and isinstance(getattr(model, f.name), float)
    ]
    out = []
    for _ in range(n):
        for _attempt in range(100):
            factors = rng.uniform(1 - spread, 1 + spread, size=len(keys))
            try:
                out.append(
                    replace(model, **{k: getattr(model, k) * f for k, f in zip(keys, factors)})
                )
                break
            except ValidationError:
                continue
        else:  # pragma: no cover - only for spreads that break the model's constraints
            raise ValidationError(
                describe("spread", "a spread the model's constraints allow", spread)
            )
    return out
