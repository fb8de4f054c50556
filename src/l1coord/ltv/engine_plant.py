r"""An LTV plant on the compiled engine (:class:`LTVEnginePlant`).

``x' = A(t) x + B(t) u + s d(t)``, every state measured; the switch ``s`` in {0, 1}
(``disturbance=``) is a parameter, so runs with and without the disturbance term are
one compiled loop.  A ``from_sympy`` plant's kernel is generated from its expressions
(:mod:`l1coord.ltv.sympy_source`); a plant of callables is tabulated on a uniform grid
and evaluated by cubic Hermite interpolation (:func:`ltv_hermite_derivative`).
See :mod:`l1coord.ltv.engine`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_vector, positive
from ..errors import ParameterTypeError, ValidationError, describe
from ..models.base import SelectedOutputPlant
from ..sim.codegen import Kernel
from .plant import LTVPlant
from .sympy_source import sympy_source

__all__ = ["LTVEnginePlant", "ltv_hermite_derivative"]


def ltv_hermite_derivative(t, x, u, p, dx):
    """Kernel ``x' = A(t) x + B(t) u + s d(t)`` from a cubic-Hermite table (callables path).

    ``p = [s, n, m, nt, t0, dt, rows]``; a row holds ``A, B, d`` then ``A', B', d'`` (row-major),
    ``2 (n n + n m + n)`` numbers.  Clamped outside ``[t0, t0 + (nt - 1) dt]``.
    """
    s = p[0]
    n = int(p[1])
    m = int(p[2])
    nt = int(p[3])
    t0 = p[4]
    dt = p[5]
    half = n * n + n * m + n
    length = 2 * half
    r = (t - t0) / dt
    if r <= 0.0:
        i = 0
        f = 0.0
    elif r >= nt - 1:
        i = nt - 2
        f = 1.0
    else:
        i = int(r)
        f = r - i
    h00 = (1.0 + 2.0 * f) * (1.0 - f) * (1.0 - f)
    h10 = f * (1.0 - f) * (1.0 - f) * dt
    h01 = f * f * (3.0 - 2.0 * f)
    h11 = f * f * (f - 1.0) * dt
    a = 6 + i * length
    b = a + length
    for k in range(n):
        acc = 0.0
        for e in range(n + m + 1):
            if e < n:
                idx = k * n + e
                factor = x[e]
            elif e < n + m:
                idx = n * n + k * m + (e - n)
                factor = u[e - n]
            else:
                idx = n * n + n * m + k
                factor = s
            val = (
                h00 * p[a + idx]
                + h10 * p[a + half + idx]
                + h01 * p[b + idx]
                + h11 * p[b + half + idx]
            )
            acc += val * factor
        dx[k] = acc


@dataclass(frozen=True, eq=False)
class LTVEnginePlant(SelectedOutputPlant):
    r"""The plant ``x' = A(t) x + B(t) u + s d(t)`` for :func:`l1coord.sim.simulate`.

    Parameters
    ----------
    plant : LTVPlant
        SymPy plants get a generated kernel (exact data); callables plants a cubic-Hermite
        table on ``grid`` (see the module docstring for the error).
    x0 : (n,) array_like
        Initial state.
    disturbance : bool
        ``s = 1`` applies ``d(t)``, ``s = 0`` removes it (same compiled loop).  Ignored for a
        plant without ``d``.
    grid : (t0, t1, dt), optional
        Tabulation grid of the callables path (required there, ignored on the SymPy path); it
        must cover the run.
    name : str

    Attributes
    ----------
    n_states, n_inputs, n_outputs : int
    output_index : tuple of int
        All states are measured.
    params : ndarray
        ``[s, lifted constants]`` (SymPy) or ``[s, n, m, nt, t0, dt, rows]`` (callables).
    """

    plant: LTVPlant
    x0: np.ndarray
    disturbance: bool = True
    grid: tuple | None = None
    name: str = "LTV plant"
    source: str | None = field(init=False, default=None)
    params: np.ndarray = field(init=False)

    def __post_init__(self):
        if not isinstance(self.plant, LTVPlant):
            raise ParameterTypeError(describe("plant", "an LTVPlant", self.plant))
        if not isinstance(self.disturbance, (bool, np.bool_)):
            raise ParameterTypeError(describe("disturbance", "a bool", self.disturbance))
        n = self.plant.n_states
        object.__setattr__(self, "x0", as_vector("x0", self.x0, n))
        s = 1.0 if (self.disturbance and self.plant.d is not None) else 0.0
        if self.plant.symbolic:
            src, consts = sympy_source(self.plant.differentiation)
            object.__setattr__(self, "source", src)
            object.__setattr__(self, "params", np.concatenate([[s], consts]))
            return
        if not isinstance(self.grid, (tuple, list)) or len(self.grid) != 3:
            raise ParameterTypeError(
                describe(
                    "grid",
                    "a tabulation grid (t0, t1, dt) for a plant given by callables",
                    self.grid,
                )
            )
        t0, t1 = float(self.grid[0]), float(self.grid[1])
        dt = positive("grid[2]", self.grid[2])
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ValidationError(describe("grid", "finite t0 < t1", self.grid))
        nt = int(np.ceil((t1 - t0) / dt - 1e-9)) + 1
        times = t0 + dt * np.arange(nt)
        parts = []
        for name in ("A", "B", "d"):
            if name == "d" and self.plant.d is None:
                parts.append(np.zeros((2, nt, n)))
                continue
            D = self.plant.derivatives(name, times, 1)
            parts.append(D.reshape(2, nt, -1))
        rows = np.concatenate(
            [
                np.concatenate([p[0] for p in parts], axis=1),
                np.concatenate([p[1] for p in parts], axis=1),
            ],
            axis=1,
        )
        head = [s, n, self.plant.n_inputs, nt, t0, dt]
        object.__setattr__(self, "params", np.concatenate([head, rows.ravel()]))

    @property
    def n_states(self) -> int:
        return self.plant.n_states

    @property
    def n_inputs(self) -> int:
        return self.plant.n_inputs

    @property
    def n_outputs(self) -> int:
        return self.plant.n_states

    @property
    def output_index(self) -> tuple[int, ...]:
        return tuple(range(self.plant.n_states))

    def derivative_kernel(self) -> Kernel:
        if self.source is not None:
            return Kernel(source=self.source, role="LTV plant derivative")
        return Kernel(ltv_hermite_derivative, role="LTV plant derivative")
