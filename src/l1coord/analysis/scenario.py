"""Delay margins of registered scenarios' single-plant loops.

:func:`scenario_delay_margin` takes a scenario spec, builds its closed loop as
the scenario runs it (nominal plant, ``seed=None``) and returns
:func:`l1coord.analysis.simulated_delay_margin` with the scenario's stated
criterion (:data:`LOOPS`):

* ``ch2-mimo``: the L1 loop regulating at the operating point (reference
  amplitude 0, error ``|y|``, tolerance ``1e-3``, the scenario's horizon, delays
  up to 40 ms);
* ``l1-state-feedback``: one tracker's loop (``"l1"``, ``"nominal"`` or
  ``"mrac"``) with the example's disturbances and reference, error
  ``|y - y_undelayed|``, tolerance ``0.05``, the scenario's horizon, delays up to
  0.4 s.

Both use the ``"stability"`` rule of :class:`~l1coord.analysis.DelayCriterion`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import UnknownNameError, ValidationError, describe, did_you_mean
from .delay import DelayCriterion, DelayMarginResult, simulated_delay_margin

if TYPE_CHECKING:
    from ..models.base import AbstractPlant
    from ..references import AbstractReference
    from ..scenarios.spec import ScenarioSpec

__all__ = ["ScenarioLoop", "LOOPS", "scenario_loop", "scenario_delay_margin"]


@dataclass(frozen=True)
class ScenarioLoop:
    """How a scenario's loop is built and judged for its delay margin."""

    build: Callable  # (values, tracker) -> ((plant, controller, reference), h)
    criterion: DelayCriterion
    t_final: Callable  # values -> horizon [s]
    tau_max: float
    trackers: tuple[str, ...] = ()


def _ch2(values, tracker):
    from ..scenarios.ch2 import build_ch2

    case = build_ch2({**values, "amplitude": 0.0})
    return case, values["h"] if values["h"] is not None else values["T_s"]


def _sf(values, tracker):
    from ..scenarios.l1_state_feedback import build_trackers

    parts = build_trackers(values)
    return (parts["plant"], parts[tracker], parts["reference"]), values["h"]


LOOPS = {
    "ch2-mimo": ScenarioLoop(
        _ch2, DelayCriterion(tolerance=1e-3, target="zero"), lambda v: v["t_final"], 0.04
    ),
    "l1-state-feedback": ScenarioLoop(
        _sf,
        DelayCriterion(tolerance=0.05, target="undelayed"),
        lambda v: v["t_final"],
        0.4,
        ("l1", "nominal", "mrac"),
    ),
}


def scenario_loop(
    spec: ScenarioSpec, tracker: str | None = None
) -> tuple[tuple[AbstractPlant, Any, AbstractReference], float, ScenarioLoop]:
    """``((plant, controller, reference), h, ScenarioLoop)`` of a scenario's nominal run."""
    if spec.id not in LOOPS:
        raise UnknownNameError(
            f"scenario {spec.id!r} has no single-plant loop with a stated "
            f"delay criterion; scenarios with one: {', '.join(LOOPS)}"
        )
    loop = LOOPS[spec.id]
    if loop.trackers:
        tracker = loop.trackers[0] if tracker is None else tracker
        if tracker not in loop.trackers:
            raise ValidationError(
                describe(
                    "tracker",
                    f"one of {list(loop.trackers)}",
                    tracker,
                    hint=did_you_mean(tracker, loop.trackers).lstrip("; ") or None,
                )
            )
    values = spec.sampled_values(None)
    case, h = loop.build(values, tracker)
    return case, h, loop


def scenario_delay_margin(
    spec: ScenarioSpec,
    *,
    tracker: str | None = None,
    criterion: DelayCriterion | None = None,
    tau_max: float | None = None,
    rel_tol: float = 0.02,
    record_every: int = 10,
) -> DelayMarginResult:
    """Time-delay margin of a scenario's loop (module docstring for the criteria)."""
    case, h, loop = scenario_loop(spec, tracker)
    values = spec.sampled_values(None)
    return simulated_delay_margin(
        case,
        t_final=loop.t_final(values),
        h=h,
        tau_max=loop.tau_max if tau_max is None else tau_max,
        criterion=loop.criterion if criterion is None else criterion,
        rel_tol=rel_tol,
        record_every=record_every,
    )
