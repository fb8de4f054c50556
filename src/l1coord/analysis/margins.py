"""Classical stability margins of a linear loop broken at the plant input.

Convention: the plant ``P(s)`` maps the applied input to the measured output,
the controller ``K(s)`` maps the measured output to the control (its sign
included: ``u = -k y`` is ``K = -k``), and the loop transfer matrix broken at
the plant input, in the negative-feedback convention, is

.. math::  L(s) = -K(s)\\,P(s),

so the closed loop is ``(I + L)^-1``.  An input delay ``tau`` on every channel
multiplies ``L`` by ``e^(-s tau)``.  At a gain crossover ``omega_c`` of an
eigen-locus ``lambda(j omega)`` of ``L`` (``|lambda| = 1``) the phase margin is
``PM = pi + arg lambda`` (in ``[0, 2 pi)``), and the delay that closes it is
``PM / omega_c``; the **time-delay margin** is the smallest such delay over all
crossovers and loci.  At a phase crossover (``lambda`` real and negative) the
gain margin is ``1 / |lambda|``.  For one input the eigen-locus is ``L`` itself
and these are the textbook margins (e.g. K. J. Astrom and R. M. Murray,
*Feedback Systems*, 2nd ed., 2021, section 10.3).  Margins of one channel with
the others closed (loop-at-a-time) are :func:`loop_at_a_time_margins`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.optimize

from ..errors import ParameterTypeError, ShapeError, describe
from ..lti import StateSpace, as_state_space

if TYPE_CHECKING:
    from ..models.base import AbstractPlant

__all__ = ["Margins", "loop_transfer", "margins", "loop_margins", "loop_at_a_time_margins"]


@dataclass(frozen=True)
class Margins:
    """Margins of a loop (see the module docstring).

    Attributes
    ----------
    delay_margin : float
        Smallest input delay [s] that brings a closed-loop pole to the imaginary
        axis; ``inf`` without gain crossover, ``0`` for an unstable closed loop.
    phase_margin : float
        Phase margin [rad] at the crossover that sets the delay margin.
    crossover_frequency : float
        That crossover [rad/s] (``delay_margin = phase_margin / crossover_frequency``).
    gain_margin : float
        Factor by which the loop gain can grow before instability (``inf``: none).
    lower_gain_margin : float
        Factor (< 1) by which it can shrink (``0``: none).
    phase_crossover_frequency : float
        Frequency of the phase crossover that sets ``gain_margin`` (``nan``: none).
    stable : bool
        Whether the closed loop without delay is stable.
    crossovers : tuple of (float, float)
        Every gain crossover found, as ``(omega, phase margin)``.
    """

    delay_margin: float
    phase_margin: float
    crossover_frequency: float
    gain_margin: float
    lower_gain_margin: float
    phase_crossover_frequency: float
    stable: bool
    crossovers: tuple = ()

    def as_dict(self) -> dict:
        """JSON-ready dictionary (infinities as strings)."""
        out = {}
        for key in (
            "delay_margin",
            "phase_margin",
            "crossover_frequency",
            "gain_margin",
            "lower_gain_margin",
            "phase_crossover_frequency",
        ):
            v = float(getattr(self, key))
            out[key] = v if math.isfinite(v) else str(v)
        out["stable"] = bool(self.stable)
        out["crossovers"] = [[float(w), float(p)] for w, p in self.crossovers]
        return out


def loop_transfer(plant: AbstractPlant, controller: Any) -> StateSpace:
    """``L(s) = -K(s) P(s)`` as a state-space system (plant states first).

    Parameters
    ----------
    plant : StateSpace (or a SciPy / python-control LTI object)
        From the plant input (``m`` channels) to the measured output (``p``).
    controller : StateSpace
        From the measured output (``p``) to the control (``m``).
    """
    P = as_state_space(plant)
    K = as_state_space(controller)
    if K.n_inputs != P.n_outputs or K.n_outputs != P.n_inputs:
        raise ShapeError(
            describe(
                "controller",
                f"a {P.n_inputs}x{P.n_outputs} system (from the plant's outputs to its inputs)",
                f"{K.n_outputs}x{K.n_inputs}",
            )
        )
    KP = K @ P
    return StateSpace(KP.A, KP.B, -KP.C, -KP.D)


def _closed_loop_stable(L: StateSpace) -> bool:
    m = L.n_inputs
    M = np.eye(m) + L.D
    if abs(np.linalg.det(M)) < 1e-12:
        return False
    Acl = L.A - L.B @ np.linalg.solve(M, L.C)
    return bool(np.all(np.linalg.eigvals(Acl).real < 0)) if L.n_states else True


def _grid(L: StateSpace, n: int) -> np.ndarray:
    mags = np.abs(np.linalg.eigvals(L.A)) if L.n_states else np.zeros(0)
    mags = mags[mags > 1e-9]
    lo = min(1e-3, mags.min() / 1e3) if mags.size else 1e-3
    hi = max(1e3, mags.max() * 1e3) if mags.size else 1e6
    return np.geomspace(lo, hi, n)


def _eig(L: StateSpace, w: float) -> np.ndarray:
    return np.linalg.eigvals(L.frequency_response([w])[0])


def _loci(L: StateSpace, w: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``L(j w)`` on the grid, matched from one frequency to the next."""
    G = L.frequency_response(w)
    m = G.shape[1]
    out = np.empty((w.size, m), complex)
    out[0] = np.linalg.eigvals(G[0])
    for i in range(1, w.size):
        ev = np.linalg.eigvals(G[i])
        if m > 1:
            cost = np.abs(out[i - 1][:, None] - ev[None, :])
            _, col = scipy.optimize.linear_sum_assignment(cost)
            ev = ev[col]
        out[i] = ev
    return out


def _refine(L, w0, w1, lam0, lam1, fun):
    """Root of ``fun(lambda(w))`` between ``w0`` and ``w1`` on the locus through lam0, lam1."""

    def locus(w):
        ev = _eig(L, w)
        s = (math.log(w) - math.log(w0)) / (math.log(w1) - math.log(w0))
        guess = lam0 + s * (lam1 - lam0)
        return ev[np.argmin(np.abs(ev - guess))]

    wr = scipy.optimize.brentq(lambda w: fun(locus(w)), w0, w1, xtol=1e-12 * w1, rtol=1e-12)
    return wr, locus(wr)


def margins(L: StateSpace, *, n_grid: int = 4000) -> Margins:
    """Margins of the loop transfer matrix ``L(s)`` (negative feedback, uniform delay).

    Parameters
    ----------
    L : StateSpace
        Square loop transfer matrix broken at the plant input
        (:func:`loop_transfer`).
    n_grid : int
        Frequencies of the logarithmic grid on which crossovers are bracketed
        before they are refined to rounding error.
    """
    L = as_state_space(L)
    if L.n_inputs != L.n_outputs:
        raise ShapeError(
            describe("L", "a square loop transfer matrix", f"{L.n_outputs}x{L.n_inputs}")
        )
    if isinstance(n_grid, bool) or not isinstance(n_grid, int) or n_grid < 10:
        raise ParameterTypeError(describe("n_grid", "an integer >= 10", n_grid))
    stable = _closed_loop_stable(L)
    w = _grid(L, n_grid)
    lam = _loci(L, w)
    crossings, phase_x = [], []
    for j in range(lam.shape[1]):
        mag = np.abs(lam[:, j]) - 1.0
        for i in np.nonzero(np.sign(mag[:-1]) * np.sign(mag[1:]) < 0)[0]:
            wc, lc = _refine(L, w[i], w[i + 1], lam[i, j], lam[i + 1, j], lambda z: abs(z) - 1.0)
            pm = (math.pi + math.atan2(lc.imag, lc.real)) % (2 * math.pi)
            crossings.append((wc, pm))
        im = lam[:, j].imag
        for i in np.nonzero((np.sign(im[:-1]) * np.sign(im[1:]) < 0) & (lam[:-1, j].real < 0))[0]:
            wp, lp = _refine(L, w[i], w[i + 1], lam[i, j], lam[i + 1, j], lambda z: z.imag)
            if lp.real < 0:
                phase_x.append((wp, 1.0 / abs(lp)))
    if crossings:
        delays = [pm / wc for wc, pm in crossings]
        k = int(np.argmin(delays))
        tau, pm, wc = delays[k], crossings[k][1], crossings[k][0]
    else:
        tau, pm, wc = math.inf, math.inf, math.nan
    up = [(g, wp) for wp, g in phase_x if g > 1.0]
    down = [g for wp, g in phase_x if g < 1.0]
    gm, wgm = min(up) if up else (math.inf, math.nan)
    return Margins(
        delay_margin=tau if stable else 0.0,
        phase_margin=pm,
        crossover_frequency=wc,
        gain_margin=gm,
        lower_gain_margin=max(down) if down else 0.0,
        phase_crossover_frequency=wgm,
        stable=stable,
        crossovers=tuple(sorted(crossings)),
    )


def loop_margins(plant: AbstractPlant, controller: Any, *, n_grid: int = 4000) -> Margins:
    """:func:`margins` of ``L = -K P`` (the same delay on every input channel)."""
    return margins(loop_transfer(plant, controller), n_grid=n_grid)


def loop_at_a_time_margins(
    plant: AbstractPlant, controller: Any, *, n_grid: int = 4000
) -> list[Margins]:
    """Margins of each input channel broken alone, the other channels closed."""
    L = loop_transfer(plant, controller)
    m = L.n_inputs
    out = []
    for i in range(m):
        e = np.zeros((m, 1))
        e[i] = 1.0
        S = np.eye(m) - e @ e.T
        # d = e_i v - S w, w = C x + D d  =>  d = (I + S D)^-1 (e_i v - S C x)
        M = np.linalg.inv(np.eye(m) + S @ L.D)
        A = L.A - L.B @ M @ S @ L.C
        B = L.B @ M @ e
        C = e.T @ (L.C - L.D @ M @ S @ L.C)
        D = e.T @ L.D @ M @ e
        out.append(margins(StateSpace(A, B, C, D), n_grid=n_grid))
    return out
