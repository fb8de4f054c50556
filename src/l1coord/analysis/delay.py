"""Time-delay margin of a closed loop by simulation.

The engine's input delay line (``simulate(..., input_delay=tau)``) holds the
controller's output for ``tau`` before the plant receives it.  A run *passes*
the :class:`DelayCriterion` when

1. it stays bounded: no plant state leaves ``divergence_bound`` over the horizon,
   and
2. it tracks: with ``e`` the largest ``|y_i - target_i|`` over the final ``window``
   seconds, for the checked outputs ``i`` and the target being the reference,
   zero, the run without delay, or a recorded signal such as ``y_des``:

   * ``rule="tracking"``: ``e <= tolerance``;
   * ``rule="stability"`` (default): ``e <= tolerance``, or ``e`` smaller than
     ``e_prev``, the same maximum over the window before it (the error still
     decays at the end of the horizon).

The tracking rule asks for the stated accuracy within the horizon; close to
the margin the closed loop decays slowly, so over a finite horizon it finds a
smaller delay than the stability boundary.  The stability rule finds the
boundary itself (a sustained oscillation neither decays nor grows), the quantity
that the analytic margin ``PM / omega_c`` measures; both windows must span
several periods of the oscillation at crossover.

The margin is the largest delay that passes, found by a scan of ``[0, tau_max]``
followed by bisection (several delays per round, run in parallel in one
compiled batch) down to a relative width ``rel_tol``.  The search assumes that
passing is monotone in ``tau`` up to the first failure; the scan brackets the
first failing delay it meets.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import positive, positive_int
from ..errors import ValidationError, describe
from ..sim import simulate_batch

if TYPE_CHECKING:
    from ..models.base import AbstractPlant
    from ..references import AbstractReference
    from ..sim.result import SimulationResult

__all__ = [
    "DelayCriterion",
    "DelayMarginResult",
    "as_criterion",
    "margin_search",
    "simulated_delay_margin",
    "tracking_error",
    "window_errors",
]


@dataclass(frozen=True)
class DelayCriterion:
    """When a delayed run counts as bounded and tracking (module docstring).

    Parameters
    ----------
    tolerance : float
        Largest allowed ``max |y - target|`` over the final window.
    window : float, optional
        Length [s] of the final window; the last quarter of the horizon by default.
    target : str
        ``"reference"`` (``r``, channel by channel), ``"zero"`` (regulation),
        ``"undelayed"`` (the same loop without delay) or the name of a recorded
        signal of the controller (e.g. ``"y_des"``).
    outputs : tuple of int, optional
        Checked output indices (all by default).
    rule : {"stability", "tracking"}
        Pass rule (module docstring).
    """

    tolerance: float = 0.05
    window: float | None = None
    target: str = "reference"
    outputs: tuple[int, ...] | None = None
    rule: str = "stability"

    def __post_init__(self):
        positive("tolerance", self.tolerance)
        if self.window is not None:
            positive("window", self.window)
        if not isinstance(self.target, str):
            raise ValidationError(
                describe(
                    "target",
                    "'reference', 'zero', 'undelayed' or a recorded signal name",
                    self.target,
                )
            )
        if self.rule not in ("stability", "tracking"):
            raise ValidationError(describe("rule", "'stability' or 'tracking'", self.rule))

    def passes(self, errors: tuple[float, float]) -> bool:
        """Whether ``(e_prev, e)`` of :func:`tracking_error` pass this criterion."""
        e_prev, e = errors
        if not math.isfinite(e):
            return False
        return e <= self.tolerance or (self.rule == "stability" and e < e_prev)

    def describe(self) -> dict:
        return {
            "tolerance": self.tolerance,
            "window_s": self.window,
            "target": self.target,
            "outputs": None if self.outputs is None else list(self.outputs),
            "rule": self.rule,
        }


@dataclass(frozen=True)
class DelayMarginResult:
    """Outcome of :func:`simulated_delay_margin`.

    Attributes
    ----------
    margin : float
        Largest delay found to pass [s] (``upper`` bounds the first failure).
    upper : float
        Smallest delay found to fail (``inf`` when none up to ``tau_max`` failed).
    bracketed : bool
        False when every delay up to ``tau_max`` passed (the margin is at least
        ``tau_max``) or when the loop fails without delay (``margin = 0``).
    passes_without_delay : bool
    evaluations : list of (float, bool, float)
        ``(tau, passed, error)`` of every run, in order.
    criterion : DelayCriterion
    """

    margin: float
    upper: float
    bracketed: bool
    passes_without_delay: bool
    evaluations: list = field(default_factory=list)
    criterion: DelayCriterion | None = None

    def as_dict(self) -> dict:
        up = self.upper if math.isfinite(self.upper) else str(self.upper)
        return {
            "margin_s": self.margin,
            "upper_s": up,
            "bracketed": self.bracketed,
            "passes_without_delay": self.passes_without_delay,
            "evaluations": [
                [t, bool(p), e if math.isfinite(e) else str(e)] for t, p, e in self.evaluations
            ],
            "criterion": None if self.criterion is None else self.criterion.describe(),
        }


def tracking_error(
    res: SimulationResult,
    criterion: DelayCriterion,
    t_final: float,
    undelayed: SimulationResult | None = None,
) -> tuple[float, float]:
    """``max |y - target|`` over the window before the final one and over the final one.

    ``(inf, inf)`` for a run that diverged.
    """
    inf = (math.inf, math.inf)
    if res.status.value != "success":
        return inf
    t = res.time
    y = res.signals["y"]
    idx = list(range(y.shape[1])) if criterion.outputs is None else list(criterion.outputs)
    if criterion.target == "reference":
        tgt = res.signals["r"][:, : len(idx)]
    elif criterion.target == "zero":
        tgt = np.zeros((t.size, len(idx)))
    elif criterion.target == "undelayed":
        if undelayed is None or undelayed.status.value != "success":
            return inf
        tgt = undelayed.signals["y"][:, idx]
    elif criterion.target in res.signals:
        tgt = res.signals[criterion.target][:, : len(idx)]
    else:
        raise ValidationError(
            describe(
                "criterion.target",
                f"'reference', 'zero', 'undelayed' or one of {sorted(res.signals)}",
                criterion.target,
            )
        )
    return window_errors(t, np.abs(y[:, idx] - tgt), criterion, t_final)


def window_errors(
    t: np.ndarray, err: np.ndarray, criterion: DelayCriterion, t_final: float
) -> tuple[float, float]:
    """``(e_prev, e)``: the largest of ``err`` (time along its first axis) over the window
    before the final one and over the final window of ``criterion``.

    ``(inf, inf)`` when ``err`` is not finite or the final window holds no time.
    """
    window = criterion.window if criterion.window is not None else 0.25 * t_final
    keep = t >= t_final - window - 1e-12
    before = (t >= t_final - 2 * window - 1e-12) & ~keep
    if not np.all(np.isfinite(err)) or not keep.any():
        return math.inf, math.inf
    e = float(err[keep].max())
    return (float(err[before].max()) if before.any() else math.inf), e


def as_criterion(criterion: DelayCriterion | None) -> DelayCriterion:
    """``criterion``, or ``DelayCriterion()`` for ``None``; anything else is refused."""
    criterion = DelayCriterion() if criterion is None else criterion
    if not isinstance(criterion, DelayCriterion):
        raise ValidationError(describe("criterion", "a DelayCriterion", criterion))
    return criterion


def simulated_delay_margin(
    case: tuple[AbstractPlant, Any, AbstractReference],
    *,
    t_final: float,
    tau_max: float,
    h: float | None = None,
    method: str = "rk4",
    criterion: DelayCriterion | None = None,
    rel_tol: float = 0.01,
    points: int = 3,
    record_every: int = 1,
    divergence_bound: float = 1e6,
    threads: int | None = None,
) -> DelayMarginResult:
    """Time-delay margin of one closed loop by simulation (module docstring).

    Parameters
    ----------
    case : (plant, controller, reference)
        The closed loop, as for :func:`l1coord.sim.simulate`.
    t_final : float
        Horizon of every run [s].
    tau_max : float
        Largest delay tried [s].
    h, method, record_every, divergence_bound
        As in :func:`l1coord.sim.simulate`.
    criterion : DelayCriterion, optional
        Pass/fail rule (default: ``DelayCriterion()``).
    rel_tol : float
        Stop when ``upper - margin <= rel_tol * upper``.
    points : int
        Delays per round, run as one parallel batch.
    threads : int, optional
        Numba threads of the batches.

    Returns
    -------
    DelayMarginResult
    """
    criterion = as_criterion(criterion)
    t_final = positive("t_final", t_final)
    case = tuple(case)
    kw = dict(
        t_final=t_final,
        h=h,
        method=method,
        record_every=record_every,
        divergence_bound=divergence_bound,
        threads=threads,
    )
    undelayed = None

    def run(taus):
        nonlocal undelayed
        results = simulate_batch([case] * len(taus), input_delay=list(taus), **kw)
        if undelayed is None and taus[0] == 0.0:
            undelayed = results[0]
        return [tracking_error(res, criterion, t_final, undelayed) for res in results]

    return margin_search(run, tau_max=tau_max, criterion=criterion, rel_tol=rel_tol, points=points)


def margin_search(
    run: Callable[[list[float]], list[tuple[float, float]]],
    *,
    tau_max: float,
    criterion: DelayCriterion,
    rel_tol: float,
    points: int,
) -> DelayMarginResult:
    """The scan of ``[0, tau_max]`` and the bisection of the module docstring.

    ``run(taus)`` simulates the loop with each delay of ``taus`` (the first round
    starts with ``0.0``) and returns each run's ``(e_prev, e)`` (``(inf, inf)`` for a
    run that diverged); ``criterion.passes`` decides each run.  ``tau_max``, ``rel_tol``
    and ``points`` are checked before the first run.
    """
    tau_max = positive("tau_max", tau_max)
    rel_tol = positive("rel_tol", rel_tol)
    points = positive_int("points", points)
    evaluations: list[tuple[float, bool, float]] = []

    def judged(taus):
        out = []
        for tau, errs in zip(taus, run(taus)):
            ok = criterion.passes(errs)
            evaluations.append((float(tau), bool(ok), float(errs[1])))
            out.append(ok)
        return out

    scan = [0.0] + [tau_max * (i + 1) / points for i in range(points)]
    passed = judged(scan)
    if not passed[0]:
        return DelayMarginResult(0.0, 0.0, False, False, evaluations, criterion)
    if all(passed):
        return DelayMarginResult(tau_max, math.inf, False, True, evaluations, criterion)
    first = passed.index(False)
    lo, hi = scan[first - 1], scan[first]
    while hi - lo > rel_tol * hi:
        taus = [lo + (hi - lo) * (i + 1) / (points + 1) for i in range(points)]
        ok = judged(taus)
        if all(ok):
            lo = taus[-1]
        else:
            f = ok.index(False)
            hi = taus[f]
            lo = taus[f - 1] if f > 0 else lo
    return DelayMarginResult(lo, hi, True, True, evaluations, criterion)
