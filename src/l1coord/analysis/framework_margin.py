"""Time-delay margin of the chapter-5 framework's tracking loops by simulation.

``simulate_framework(..., input_delay=tau)`` holds every tracker's output for
``tau`` before its real agent receives it (the same delay on every
tracker-to-agent channel; the ideal network is not delayed).  The tracked
error is the framework's own, ``e_i(t) = ||q_i(t) - target_i(t)||`` per agent,
with ``target_i`` the ideal agent's position ``q_i^id`` (``target="reference"``)
or the real position of the run without delay (``target="undelayed"``).  A run
passes the :class:`~l1coord.analysis.delay.DelayCriterion` when it stays
bounded and the largest ``e_i`` over the checked agents (``outputs``: agent
indices, all by default) over the final window passes the criterion's rule;
the search (scan, then bisection) is the one of
:func:`~l1coord.analysis.delay.simulated_delay_margin`.

Because ideal agents exchange only ideal states, the ideal network is the same
in every run: the delay acts on each agent's own tracking loop, and the margin
is that of the least robust agent.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .._validate import positive
from ..errors import ValidationError, describe
from .delay import (
    DelayCriterion,
    DelayMarginResult,
    as_criterion,
    margin_search,
    window_errors,
)

if TYPE_CHECKING:
    from ..framework import Framework, FrameworkResult

__all__ = ["framework_delay_margin", "framework_tracking_error"]

_TARGETS = ("reference", "undelayed")


def framework_tracking_error(
    res: FrameworkResult,
    criterion: DelayCriterion,
    t_final: float,
    undelayed: FrameworkResult | None = None,
) -> tuple[float, float]:
    """``max_i ||q_i - target_i||`` over the window before the final one and the final one.

    ``(inf, inf)`` for a run that diverged (module docstring for the target).
    """
    inf = (math.inf, math.inf)
    if res.status.value != "success":
        return inf
    if criterion.target == "reference":
        target = res.q_ideal
    else:  # "undelayed", checked by framework_delay_margin
        if undelayed is None or undelayed.status.value != "success":
            return inf
        target = undelayed.q
    agents = list(range(res.q.shape[1])) if criterion.outputs is None else list(criterion.outputs)
    err = np.linalg.norm(res.q[:, agents] - target[:, agents], axis=-1)
    return window_errors(res.time, err, criterion, t_final)


def framework_delay_margin(
    framework: Framework,
    *,
    t_final: float,
    h: float,
    tau_max: float,
    criterion: DelayCriterion | None = None,
    rel_tol: float = 0.01,
    points: int = 3,
    ideal_every: int = 1,
    record_every: int = 1,
    divergence_bound: float = 1e6,
) -> DelayMarginResult:
    """Time-delay margin of a framework's tracking loops by simulation (module docstring).

    Parameters
    ----------
    framework : Framework
        Ideal network, real agents and tracker, as for
        :func:`l1coord.framework.simulate_framework`.
    t_final, h : float
        Horizon and step of every run [s].
    tau_max : float
        Largest delay tried [s].
    criterion : DelayCriterion, optional
        Pass/fail rule (default ``DelayCriterion()``); its ``target`` is
        ``"reference"`` (the ideal agents) or ``"undelayed"``, its ``outputs`` the
        checked agents.
    rel_tol, points
        As in :func:`~l1coord.analysis.delay.simulated_delay_margin` (the runs of one
        round go one after the other: the framework loop has no batch form).
    ideal_every, record_every, divergence_bound
        As in :func:`~l1coord.framework.simulate_framework`.

    Returns
    -------
    DelayMarginResult
    """
    from ..framework import Framework, simulate_framework

    if not isinstance(framework, Framework):
        raise ValidationError(describe("framework", "a Framework", type(framework).__name__))
    criterion = as_criterion(criterion)
    if criterion.target not in _TARGETS:
        raise ValidationError(
            describe(
                "criterion.target",
                "'reference' (the ideal agents) or 'undelayed'",
                criterion.target,
            )
        )
    n = len(framework.agents)
    if criterion.outputs is not None:
        bad = [i for i in criterion.outputs if not (isinstance(i, int | np.integer) and 0 <= i < n)]
        if bad or not criterion.outputs:
            raise ValidationError(
                describe("criterion.outputs", f"agent indices in [0, {n})", criterion.outputs)
            )
    t_final = positive("t_final", t_final)
    kw = dict(
        t_final=t_final,
        h=h,
        ideal_every=ideal_every,
        record_every=record_every,
        divergence_bound=divergence_bound,
        throw=False,
    )
    undelayed = None

    def run(taus):
        nonlocal undelayed
        out = []
        for tau in taus:
            res = simulate_framework(framework, input_delay=float(tau), **kw)
            if undelayed is None and tau == 0.0:
                undelayed = res
            out.append(framework_tracking_error(res, criterion, t_final, undelayed))
        return out

    return margin_search(run, tau_max=tau_max, criterion=criterion, rel_tol=rel_tol, points=points)
