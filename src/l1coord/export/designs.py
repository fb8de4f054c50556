"""The exportable design of a scenario: its controller, step, plant and reference.

:func:`scenario_design` builds, from a scenario's parameter values, the very
objects its runner simulates, so that ``l1coord export c SCENARIO`` exports the
controller of ``l1coord run SCENARIO`` with the same ``--set`` overrides.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import UnknownNameError, did_you_mean

__all__ = ["ScenarioDesign", "scenario_design", "EXPORTABLE_SCENARIOS"]


@dataclass(frozen=True, eq=False)
class ScenarioDesign:
    """What a scenario simulates, for the exporter.

    Attributes
    ----------
    controller
        The designed controller.
    h : float
        The scenario's integration step (the rate of the exported ``step``).
    plant, reference
        The scenario's plant and reference (for the closed-loop check).
    t_final : float
        The scenario's horizon [s].
    method : str
        The scenario's plant stepper.
    values : dict
        The scenario's parameter values (written into the comment block).
    """

    controller: object
    h: float
    plant: object
    reference: object
    t_final: float
    method: str
    values: dict


def _ch2(values: dict) -> ScenarioDesign:
    from ..scenarios.ch2 import build_ch2

    plant, ctrl, ref = build_ch2(values)
    h = ctrl.T_s if values["h"] is None else float(values["h"])
    return ScenarioDesign(ctrl, h, plant, ref, float(values["t_final"]), values["method"], values)


def _l1_state_feedback(values: dict) -> ScenarioDesign:
    from ..scenarios.l1_state_feedback import build_trackers

    parts = build_trackers(values)
    return ScenarioDesign(
        parts["l1"],
        float(values["h"]),
        parts["plant"],
        parts["reference"],
        float(values["t_final"]),
        "rk4",
        values,
    )


_BUILDERS = {"ch2-mimo": _ch2, "l1-state-feedback": _l1_state_feedback}

#: Scenario ids :func:`scenario_design` knows.
EXPORTABLE_SCENARIOS = tuple(_BUILDERS)


def scenario_design(spec) -> ScenarioDesign:
    """The design of the scenario ``spec`` (a :class:`~l1coord.scenarios.spec.ScenarioSpec`
    with its parameter values), at its nominal values.

    Raises
    ------
    UnknownNameError
        For a scenario without a single exportable controller.
    """
    build = _BUILDERS.get(spec.id)
    if build is None:
        raise UnknownNameError(
            f"scenario {spec.id!r} has no single exportable controller; export one of "
            f"{', '.join(EXPORTABLE_SCENARIOS)}, or call l1coord.export.to_c on a design"
            f"{did_you_mean(spec.id, EXPORTABLE_SCENARIOS)}"
        )
    return build(dict(spec.sampled_values(None)))
