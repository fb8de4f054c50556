r"""Practical tracking for slowly varying LTV systems (section 3.2.2; our construction).

Eigenvalue assignment (:class:`~l1coord.ltv.canonical.LTVDesign`) stabilises but does not
track.  **Our choice** of the practical tracking design, documented as such: add a reference
input ``v`` where the inputs enter the canonical form,

    ``u = -K(t) x + u_d(t) + Gamma(t)^-1 v(t)``,

so that, with the disturbance cancelled, the closed loop is exactly LTI in the canonical
state: ``xi' = C_b xi + E v``, ``y = C T^-1 (xi - w)`` (``C_b`` the block companion matrix,
``E = [e_sigma_1 .. e_sigma_m]``).  Freezing ``t`` in the output map, the frozen-time DC gain
from ``v`` to ``y`` is ``H(t) = -C T(t)^-1 C_b^-1 E`` and the frozen-time feed-forward
``v = H(t)^-1 (r + C T^-1 w)`` makes the frozen-time DC gain from ``r`` to ``y`` the identity.
In the original input this is ``u = -K x + F(t) r - sum_a G~_a(t) d^(a)`` with
``F = Gamma^-1 H^-1`` and ``G~_a = G_a - F C T^-1 W_a``.

Error bound against the rate of variation.  With ``xi_ss = -C_b^-1 E v`` and
``e = xi - xi_ss`` one has exactly ``y - r = C T^-1 e`` and ``e' = C_b e + C_b^-1 E v'``.  With
``P`` solving ``C_b^T P + P C_b = -I``, ``||e^(C_b s)|| <= c e^(-lambda s)``,
``c = sqrt(lambda_max(P)/lambda_min(P))``, ``lambda = 1/(2 lambda_max(P))``, hence

    ``|y(t) - r(t)| <= sup||C T^-1|| (c e^(-lambda t) |e(0)| + (c/lambda) sup|C_b^-1 E v'|)``.

``v'`` is proportional to the rate of variation of ``T``, ``w`` and ``r``: for coefficients
``a0 + a1 sin(omega t)`` and a constant reference it is ``O(a1 omega)``, and for an LTI plant
with constant ``r`` the error tends to zero.  The suprema are taken over a grid and ``v'`` by a
fourth-order central difference, so the computed bound is an estimate at grid resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .._validate import as_array, positive
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from .canonical import LTVDesign

__all__ = ["TrackingDesign", "TrackingBound", "reference_values"]


def reference_values(reference, times: np.ndarray, m: int) -> np.ndarray:
    """Evaluate a reference on ``times``: ``(nt, m)``.

    ``reference`` is a constant vector of length ``m`` or a callable of an array of times
    returning ``(nt,)`` (one output) or ``(nt, m)``.
    """
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if callable(reference):
        val = np.asarray(reference(times), dtype=np.float64)
        if val.ndim == 0:
            val = np.full((times.size, m), float(val))
        elif val.ndim == 1 and m == 1 and val.size == times.size:
            val = val[:, None]
        elif val.ndim == 1 and val.size == m:
            val = np.broadcast_to(val, (times.size, m))
        if val.shape != (times.size, m):
            raise ShapeError(
                describe("reference", f"values of shape ({times.size}, {m})", f"shape {val.shape}")
            )
        return np.array(val, dtype=np.float64)
    val = np.atleast_1d(np.asarray(reference, dtype=np.float64))
    if val.shape != (m,):
        raise ShapeError(
            describe("reference", f"a constant of length {m} or a callable", reference)
        )
    return np.broadcast_to(val, (times.size, m)).copy()


@dataclass(frozen=True)
class TrackingBound:
    r"""Tracking error bound ``output_gain * (c e^(-decay t) |e0| + (c/decay) rate)``.

    Attributes
    ----------
    output_gain : float
        ``sup ||C T^-1||`` on the grid.
    c, decay : float
        Lyapunov constants of the block companion matrix.
    rate : float
        ``sup |C_b^-1 E v'|`` on the grid.
    asymptotic : float
        ``output_gain * c * rate / decay``.
    """

    output_gain: float
    c: float
    decay: float
    rate: float
    asymptotic: float

    def envelope(self, times, initial_error: float) -> np.ndarray:
        """The bound on ``|y - r|`` at ``times`` (measured from ``times[0]``)."""
        t = np.asarray(times, dtype=np.float64)
        return self.output_gain * (
            self.c * np.exp(-self.decay * (t - t[0])) * initial_error
            + self.c * self.rate / self.decay
        )


@dataclass(frozen=True, eq=False)
class TrackingDesign:
    r"""Frozen-time feed-forward for practical tracking (our choice; see module docstring).

    Parameters
    ----------
    design : LTVDesign
    output : (m, n) array_like
        Output matrix ``C`` of ``y = C x``, as many outputs as inputs.
    cancel_disturbance : bool
        Include the exact cancellation of the known (or estimated) ``d`` and its offset on
        ``y``; ``False`` leaves the disturbance uncompensated.

    Raises
    ------
    ValidationError
        The frozen-time DC gain ``H(t)`` is singular on the design's check grid (e.g. an
        output with a zero at ``s = 0``).
    """

    design: LTVDesign
    output: np.ndarray
    cancel_disturbance: bool = True

    def __post_init__(self):
        if not isinstance(self.design, LTVDesign):
            raise ParameterTypeError(describe("design", "an LTVDesign", self.design))
        n, m = self.design.n_states, self.design.n_inputs
        C = as_array("output", np.atleast_2d(self.output), shape=(m, n))
        object.__setattr__(self, "output", C)
        if not isinstance(self.cancel_disturbance, bool):
            raise ParameterTypeError(
                describe("cancel_disturbance", "a bool", self.cancel_disturbance)
            )
        t0, t1 = self.design.horizon
        grid = np.linspace(t0, t1, self.design.check_points)
        data = self.design.evaluate(grid)
        H = self._dc_gain(data)
        sv = np.linalg.svd(H, compute_uv=False)
        # scale of H: ||C T^-1|| ||C_b^-1 E|| (a relative test on H alone fails for m = 1)
        scale = np.linalg.norm(C @ data.T_inv, ord=2, axis=(-2, -1)) * np.linalg.norm(
            self._M(), ord=2
        )
        rel = sv[:, -1] / scale
        i = int(np.argmin(rel))
        if rel[i] <= 1e-9:
            raise ValidationError(
                describe(
                    "output",
                    "an output whose frozen-time DC gain H(t) = -C T^-1 C_b^-1 E is nonsingular",
                    f"smallest singular value {sv[i, -1]:.3e} at t={float(grid[i])!r}",
                )
            )

    def _M(self) -> np.ndarray:
        Cb = self.design.closed_loop_matrix()
        E = np.eye(self.design.n_states)[:, self.design.input_rows()]
        return np.linalg.solve(Cb, E)

    def _dc_gain(self, data) -> np.ndarray:
        return -(self.output @ data.T_inv) @ self._M()

    def gains(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(K, F, G~)`` on ``times``: shapes ``(nt, m, n)``, ``(nt, m, m)``, ``(q, nt, m, n)``.

        The control is ``u = -K x + F r - sum_a G~_a d^(a)``; ``G~`` is zero when
        ``cancel_disturbance`` is false.
        """
        data = self.design.evaluate(times)
        H = self._dc_gain(data)
        F = np.linalg.inv(data.Gamma) @ np.linalg.inv(H)
        if self.cancel_disturbance:
            CTi = self.output @ data.T_inv
            Gt = data.G - (F @ CTi)[None] @ data.W
        else:
            Gt = np.zeros_like(data.G)
        return data.K, F, Gt

    def feedforward(self, times, reference) -> np.ndarray:
        """``u_ff = F r - sum_a G~_a d^(a)`` with the plant's known ``d``: ``(nt, m)``."""
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        _, F, Gt = self.gains(times)
        r = reference_values(reference, times, self.design.n_inputs)
        u = np.einsum("tij,tj->ti", F, r)
        if self.cancel_disturbance and self.design.plant.d is not None:
            u -= np.einsum("atij,atj->ti", Gt, self.design.disturbance_derivatives(times))
        return u

    def reference_input(self, times, reference) -> np.ndarray:
        """``v = H^-1 (r + C T^-1 w)``: the reference input of the canonical loop, ``(nt, m)``."""
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        data = self.design.evaluate(times)
        H = self._dc_gain(data)
        r = reference_values(reference, times, self.design.n_inputs)
        if self.cancel_disturbance and self.design.plant.d is not None:
            w = np.einsum("atij,atj->ti", data.W, self.design.disturbance_derivatives(times))
            r = r + np.einsum("ij,tjk,tk->ti", self.output, data.T_inv, w)
        return np.linalg.solve(H, r[..., None])[..., 0]

    def canonical_error(self, times, states, reference) -> np.ndarray:
        """``e = xi - xi_ss = xi + C_b^-1 E v``; ``y - r = C T^-1 e`` exactly: ``(nt, n)``."""
        xi = self.design.canonical_state(times, states, disturbance=self.cancel_disturbance)
        v = self.reference_input(times, reference)
        return xi + v @ self._M().T

    def error_bound(self, times, reference, *, step: float = 1e-3) -> TrackingBound:
        """Bound on the tracking error (module docstring), suprema over ``times``.

        Parameters
        ----------
        times : (nt,) array_like
            Grid on which ``sup ||C T^-1||`` and ``sup |C_b^-1 E v'|`` are taken.
        reference : constant or callable
            See :func:`reference_values`.
        step : float
            Step of the fourth-order central difference for ``v'``.

        Raises
        ------
        ValidationError
            ``cancel_disturbance`` is false while the plant has a disturbance (the bound
            assumes the disturbance is cancelled).
        """
        if not self.cancel_disturbance and self.design.plant.d is not None:
            raise ValidationError(
                describe(
                    "cancel_disturbance",
                    "True for the error bound (it assumes d is cancelled)",
                    self.cancel_disturbance,
                )
            )
        h = positive("step", step)
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        vs = [self.reference_input(times + k * h, reference) for k in (-2, -1, 1, 2)]
        vdot = (vs[0] - 8 * vs[1] + 8 * vs[2] - vs[3]) / (12 * h)
        rate = float(np.linalg.norm(vdot @ self._M().T, axis=-1).max())
        data = self.design.evaluate(times)
        out_gain = float(np.linalg.norm(self.output @ data.T_inv, ord=2, axis=(-2, -1)).max())
        Cb = self.design.closed_loop_matrix()
        P = scipy.linalg.solve_continuous_lyapunov(Cb.T, -np.eye(Cb.shape[0]))
        ev = np.linalg.eigvalsh((P + P.T) / 2)
        c = float(np.sqrt(ev[-1] / ev[0]))
        decay = float(1.0 / (2.0 * ev[-1]))
        return TrackingBound(
            output_gain=out_gain,
            c=c,
            decay=decay,
            rate=rate,
            asymptotic=out_gain * c * rate / decay,
        )
