"""Low-pass filters ``C(s)`` of L1 controllers, in state-space form.

The chapter-2 filter is ``C(s) = -(sI - kW)^-1 kW`` (section 2.3.1) with ``W``
Hurwitz and ``k > 0``; ``W = -I`` gives ``k/(s + k)`` on every channel.  Any
other stable, strictly proper filter with unit DC gain can be given as a
:class:`LowPassFilter`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import as_square, check_hurwitz, check_nonsingular, positive
from .errors import ValidationError, describe
from .lti import StateSpace, as_state_space, zoh_matrices

__all__ = ["LowPassFilter", "chapter2_filter"]


@dataclass(frozen=True, eq=False)
class LowPassFilter:
    """A stable MIMO low-pass filter ``C(s) = C_f (sI - A_f)^-1 B_f + D_f`` with ``C(0) = I``.

    Parameters
    ----------
    system : StateSpace or any LTI accepted by :func:`l1coord.lti.as_state_space`
        Square (as many outputs as inputs), stable.
    dc_tol : float
        Tolerance of the check ``||C(0) - I||_max <= dc_tol``.
    require_strictly_proper : bool
        Refuse a feed-through ``D_f != 0`` (the L1 designs need strictly proper filters).
    """

    system: StateSpace
    dc_tol: float = 1e-9
    require_strictly_proper: bool = True

    def __post_init__(self):
        ss = as_state_space(self.system, name="system")
        if ss.n_inputs != ss.n_outputs:
            raise ValidationError(
                describe(
                    "system",
                    "a square filter (inputs = outputs)",
                    f"{ss.n_outputs} outputs, {ss.n_inputs} inputs",
                )
            )
        if ss.n_states == 0 or not ss.is_stable():
            raise ValidationError(
                describe(
                    "system",
                    "a stable filter (poles in the open left half-plane)",
                    f"poles {np.round(ss.poles(), 6)}",
                )
            )
        if self.require_strictly_proper and np.any(ss.D != 0):
            raise ValidationError(
                describe("system", "a strictly proper filter (D = 0)", f"D = {ss.D.tolist()}")
            )
        dc = ss.dc_gain()
        err = np.max(np.abs(dc - np.eye(ss.n_inputs)))
        if not err <= self.dc_tol:
            raise ValidationError(
                describe("system", "unit DC gain C(0) = I", f"C(0) = {np.round(dc, 9).tolist()}")
            )
        object.__setattr__(self, "system", ss)

    @property
    def size(self) -> int:
        """Number of channels."""
        return self.system.n_inputs

    @property
    def n_states(self) -> int:
        return self.system.n_states

    def dc_gain(self) -> np.ndarray:
        return self.system.dc_gain()

    def discretize(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH matrices ``(Ad, Bd)`` of the filter state over a step ``h``."""
        return zoh_matrices(self.system.A, self.system.B, h)

    def step_response(self, t) -> np.ndarray:
        """Response to a unit step on every input at once, shape ``(len(t), size)``,
        computed exactly from the matrix exponential."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        ss = self.system
        u = np.ones(ss.n_inputs)
        out = np.empty((t.size, ss.n_outputs))
        for i, ti in enumerate(t):
            _, Bd = zoh_matrices(ss.A, ss.B, ti) if ti > 0 else (None, np.zeros_like(ss.B))
            out[i] = ss.C @ (Bd @ u) + ss.D @ u
        return out


def chapter2_filter(k: float, W) -> LowPassFilter:
    """``C(s) = -(sI - kW)^-1 kW`` of section 2.3.1.

    Realised as ``eta' = kW eta - kW sigma``, ``nu = eta``, so ``C(0) = I``.

    Parameters
    ----------
    k : float
        Positive filter gain (bandwidth).
    W : (m, m) array_like
        Nonsingular Hurwitz matrix (Assumption 2.2.1).
    """
    k = positive("k", k)
    W = as_square("W", W)
    check_hurwitz("W", W)
    check_nonsingular("W", W)
    m = W.shape[0]
    return LowPassFilter(StateSpace(k * W, -k * W, np.eye(m), np.zeros((m, m))))
