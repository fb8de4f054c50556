"""A framework scenario with its agents in separate processes (``l1coord agents``).

:func:`run_scenario` runs a scenario of chapters 4 and 6-8 exactly as
:func:`l1coord.scenarios.run` does, except that every framework run (one per
tracker) goes through one :class:`~l1coord.distributed.Cluster` of agent
processes; the outcome is the in-process outcome's (the same ``result.nc``,
``metrics.json`` and figures), and :func:`distributed_metrics` adds each tracker's
distributed statistics for ``metrics.json``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ValidationError, describe
from .runner import _check_processes

__all__ = ["FRAMEWORK_SCENARIO_MODULES", "probe", "run_scenario", "distributed_metrics"]

#: The scenario modules whose runs are framework runs (one per tracker).
FRAMEWORK_SCENARIO_MODULES = ("ch4", "ch6", "ch7", "ch8")


class _Probe(Exception):
    def __init__(self, framework, options):
        super().__init__("probe")
        self.framework, self.options = framework, options


def probe(spec, seed):
    """The first framework a scenario would run, and its options, without running it.

    Refuses a scenario that is not a framework scenario.
    """
    from ..scenarios import run
    from ..scenarios.framework_scenarios import framework_simulator

    module = getattr(spec.runner, "__module__", "").rsplit(".", 1)[-1]
    if module not in FRAMEWORK_SCENARIO_MODULES:
        raise ValidationError(
            describe(
                "scenario",
                "a framework scenario of chapters 4, 6, 7 or 8 (its agents run as processes)",
                spec.id,
            )
        )

    def stop(framework, **options):
        raise _Probe(framework, options)

    try:
        with framework_simulator(stop):
            run(spec, seed)
    except _Probe as p:
        return p.framework, p.options
    raise ValidationError(describe("scenario", "a scenario that runs the framework", spec.id))


def check_scenario(spec, seed, processes: int):
    """Refuse what a distributed run of ``spec`` cannot do, before any process starts:
    ``processes`` beyond the number of agents, no broadcast period ``T_c``, agents that
    exchange real states.  Returns the first framework."""
    framework, _ = probe(spec, seed)
    _check_processes(processes, framework.n_agents)
    if framework.comm is None or framework.comm.T_c is None:
        raise ValidationError(
            describe(
                "T_c",
                "a broadcast period for agents in separate processes (e.g. --set T_c=0.01)",
                None,
            )
        )
    if framework.exchange != "ideal":
        raise ValidationError(describe("exchange", "'ideal'", framework.exchange))
    return framework


def run_scenario(spec, seed, cluster, *, progress=None, on_start=None):
    """Run ``spec`` with every framework run on ``cluster``; returns ``(outcome,
    results)``: the scenario's outcome and each framework run's result, in order.
    ``on_start(cluster, index)`` is called as each run starts (see
    :meth:`~l1coord.distributed.runner.Cluster.run`)."""
    from ..scenarios import run
    from ..scenarios.framework_scenarios import framework_simulator

    results = []

    def simulate(framework, **options):
        hook = None
        if on_start is not None:
            index = len(results)

            def hook(c):
                on_start(c, index)

        result = cluster.run(framework, options, on_start=hook)
        results.append(result)
        return result

    with framework_simulator(simulate):
        outcome = run(spec, seed, progress=progress)
    return outcome, results


def distributed_metrics(outcome, results) -> dict:
    """Each tracker's distributed statistics (``attrs["distributed"]`` of its run), for
    ``metrics.json``, and the run's overall status."""
    names = list(outcome.metrics.get("trackers", [f"run{i}" for i in range(len(results))]))
    per = {name: r.attrs["distributed"] for name, r in zip(names, results)}
    lags = [d["max_lag_s_any"] for d in per.values()]
    return {
        "distributed": {
            "status": outcome.status,
            "processes": next(iter(per.values()))["processes"] if per else 0,
            "clock": next(iter(per.values()))["clock"] if per else "",
            "max_lag_s": float(np.max(lags)) if lags else 0.0,
            "events": [dict(e, tracker=name) for name, d in per.items() for e in d["events"]],
            "per_tracker": per,
        }
    }
