"""Shared machinery of the chapter-4 and chapters-6-8 scenarios on the chapter-5 framework.

Every scenario of :mod:`~l1coord.scenarios.ch4`, :mod:`~l1coord.scenarios.ch6`,
:mod:`~l1coord.scenarios.ch7` and :mod:`~l1coord.scenarios.ch8` builds one ideal
network (a cooperative law of :mod:`l1coord.cooperative` on a graph) and one
heterogeneous group of uncertain real agents (:mod:`l1coord.models.agents`), and
runs the same group under each tracker (the baselines of :mod:`l1coord.l1.baselines`):

* ``l1`` -- the chapter-2 L1 output-feedback tracker (:class:`~l1coord.framework.L1Tracker`);
* ``nominal`` -- fixed-gain feedback linearisation of each agent's stated nominal
  model ``v' = A_nom v + B_nom u`` with the same target dynamics ``A_m``, no
  adaptation (:class:`~l1coord.framework.NominalTracker`);
* ``mrac`` -- Lyapunov MRAC with the regressor ``(v|v|, sin(q) cos(v), 1, v)``
  (:class:`~l1coord.framework.MRACTracker`), only when every agent is affine in
  ``u``; for groups with non-affine agents it is skipped and the metrics say so.

The ideal network never reads a real state (chapter 5), so its trajectory is the
same under every tracker; it is the reference of every coordination metric.

The parameters every such scenario declares and the agent groups are in
:mod:`~l1coord.scenarios.framework_params`; this module runs a network under the trackers,
assembles the outcome and holds the shared checks.

Seeds
-----
``seed=None`` runs the documented defaults: the agents drawn by
:func:`~l1coord.models.agents.heterogeneous` with the parameter ``agent_seed`` and
the initial conditions from ``SeedSequence(DEFAULT_SEED, spawn_key=(1,))``.  An
integer seed draws the declared uncertain parameters from ``SeedSequence(seed)``
(:meth:`~l1coord.scenarios.spec.ScenarioSpec.sampled_values`), the agents from ``SeedSequence(seed,
spawn_key=(2,))`` and the initial conditions from ``SeedSequence(seed,
spawn_key=(1,))``; the same seed gives bit-identical runs.
"""

from __future__ import annotations

import contextlib
import contextvars
import inspect
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ValidationError, describe
from ..framework import Framework, L1Tracker, MRACTracker, NominalTracker, simulate_framework
from ..metrics import control_effort, peak_abs
from ..plotting.framework import animation_gif, tracker_animation
from ..plotting.workers import Rendering, submit
from .framework_params import (
    UNCERTAIN_GROUP,
    agent_seed,
    group_params,
    make_agents,
    network_models,
    tracker_params,
)
from .network import DEFAULT_SEED, check, initial_rng
from .spec import ScenarioOutcome, ScenarioSpec

__all__ = [
    "DEFAULT_SEED",
    "NetworkSetup",
    "tracker_params",
    "group_params",
    "make_agents",
    "initial_rng",
    "run_trackers",
    "framework_simulator",
    "edge_deviation_energy",
    "network_summary",
    "check",
    "failed_checks",
    "tracking_checks",
    "deviation_checks",
    "OUTPUTS",
    "UNCERTAIN_GROUP",
    "TRACKER_NOTE",
    "METRICS_NOTE",
]

#: Files every framework scenario writes.
OUTPUTS = (
    "result.nc",
    "metrics.json",
    "figures/trajectories.png",
    "figures/tracking_error.png",
    "figures/coordination.png",
    "figures/controls.png",
    "figures/animation.gif",
)

TRACKER_NOTE = (
    "Trackers: 'l1' is the chapter-2 L1 output feedback with B_m = B_nom of "
    "each agent; 'nominal' is feedback linearisation of the agent's stated nominal model "
    "v' = A_nom v + B_nom u with the same A_m (PD feedback on the tracking error through "
    "y* = p_id + K_q (q_id - q)), no adaptation; 'mrac' is Lyapunov MRAC with the regressor "
    "(v|v|, sin(q) cos(v), 1, v) and adaptation gain mrac_gamma, run only when every agent "
    "is affine in u."
)


METRICS_NOTE = (
    "Coordination metrics are evaluated on the real agents of each tracker and on the "
    "ideal network (the reference); metrics.json gives their final values and the "
    "deviations |real - ideal|."
)


# ---------------------------------------------------------------------------- running
_SIMULATOR: contextvars.ContextVar[Callable | None] = contextvars.ContextVar(
    "framework_simulator", default=None
)


@contextlib.contextmanager
def framework_simulator(simulate: Callable) -> Iterator[None]:
    """Run every framework of the scenarios through ``simulate`` within the block.

    ``simulate(framework, **options)`` takes the arguments of
    :func:`~l1coord.framework.simulate_framework` and returns its
    :class:`~l1coord.framework.FrameworkResult` (the agents in separate processes:
    :mod:`l1coord.distributed`); outside the block, and by default,
    :func:`~l1coord.framework.simulate_framework` runs them.
    """
    token = _SIMULATOR.set(simulate)
    try:
        yield
    finally:
        _SIMULATOR.reset(token)


@dataclass(frozen=True, eq=False)
class NetworkSetup:
    """What a scenario builds before the trackers run.

    Attributes
    ----------
    law, topology
        The cooperative law and its graph object.
    agents : tuple
        The real agents.
    q0, p0 : (N, 2) ndarray
        Initial ideal (and real) positions and velocities, in the framework's frame.
    leader : (3, 2) ndarray or None
        Virtual leader ``[q_r, p_r, a_r]`` at ``t = 0``.
    offsets : (N, 2) ndarray or None
        Per-agent frame offsets ``c_i``: the physical position is the framework
        position plus ``c_i`` (chapter 4's slot frame); zero when ``None``.
    adjacency : (N, N) ndarray or None
        Edges drawn in figures for a fixed graph.
    radius : float or None
        Proximity range drawn in figures for a proximity graph.
    series : callable
        ``series(t, q, v, leader_q, leader_p) -> dict of (T,) arrays``: the
        coordination metrics over time, evaluated on physical positions.  A series
        with a keyword ``agents`` is also evaluated on a subset of the agents
        (``q[:, agents]``, ``agents`` their indices): the metrics of a run that lost
        agents then cover the agents that ran to the end; otherwise they are NaN.
    attrs : dict
        Scenario attributes saved in ``result.nc``.
    """

    law: object
    topology: object
    agents: tuple
    q0: np.ndarray
    p0: np.ndarray
    series: Callable
    leader: np.ndarray | None = None
    offsets: np.ndarray | None = None
    adjacency: np.ndarray | None = None
    radius: float | None = None
    attrs: dict | None = None


def _steps(values: dict) -> tuple[float, float, int]:
    T_s = float(values["T_s"])
    h = T_s if values["h"] is None else float(values["h"])
    ratio = values["record_dt"] / h
    rec = int(round(ratio))
    if rec < 1 or abs(ratio - rec) > 1e-6 * max(1.0, ratio):
        raise ValidationError(
            describe("record_dt", f"a positive multiple of h = {h!r}", values["record_dt"])
        )
    return T_s, h, rec


def _trackers(values: dict, agents) -> dict:
    T_s = float(values["T_s"])
    out = {
        "l1": L1Tracker(a_m=values["a_m"], k=values["k"], T_s=T_s, w=values["w"]),
        "nominal": NominalTracker(a_m=values["a_m"]),
    }
    if all(a.affine for a in agents):
        out["mrac"] = MRACTracker(a_m=values["a_m"], gamma=values["mrac_gamma"])
    chosen = values.get("trackers", "all")  # a scenario may run only some of them
    if chosen != "all":
        out = {k: v for k, v in out.items() if k in chosen.split("+")}
    return out


def _pad(arr: np.ndarray, n_t: int) -> np.ndarray:
    if arr.shape[0] == n_t:
        return arr
    out = np.full((n_t,) + arr.shape[1:], np.nan)
    out[: arr.shape[0]] = arr
    return out


def _summary(series: dict) -> dict:
    out = {}
    for name, v in series.items():
        v = np.asarray(v, dtype=float)
        ok = v[np.isfinite(v)]
        out[name] = float(v[-1]) if np.isfinite(v[-1]) else float("nan")
        if name == "min_distance" and ok.size:
            out["min_distance_over_run"] = float(ok.min())
        if name in ("leader_tracking_error", "offset_error", "formation_error") and ok.size:
            out[f"{name}_max"] = float(ok.max())
    return out


def _share(progress, index: int, count: int):
    """The callback of run ``index`` of ``count`` equal runs, reporting on the whole."""

    def report(done: int, total: int) -> None:
        progress(index * total + done, count * total)

    return report


def _start_animation(spec, values, setup, results, who, offs) -> Rendering:
    """The handle of the animation of tracker ``who`` (made in a figure worker, if any)."""
    r = results[who]
    n_t = r.time.shape[0]
    leader = None if setup.leader is None else _pad(results["l1"].leader[:, :2], n_t)[:n_t]
    return submit(
        animation_gif,
        tracker_animation(
            r.time,
            r.q + offs,
            r.q_ideal + offs,
            leader,
            values=values,
            tracker=who,
            title=spec.id,
            adjacency=setup.adjacency,
            radius=setup.radius,
        ),
    )


def run_trackers(
    spec: ScenarioSpec,
    seed: int | None,
    values: dict,
    setup: NetworkSetup,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> ScenarioOutcome:
    """Run ``setup`` under every tracker and assemble the outcome.

    The trackers' runs share one compiled loop (``compile_with`` of
    :func:`~l1coord.framework.simulate_framework`: the results of each tracker's own
    loop, bit for bit, for one compilation instead of one per tracker), unless a
    :func:`framework_simulator` runs them.

    The dataset has dimensions ``(tracker, time, agent, axis)`` with the
    coordinate ``tracker`` in ``("l1", "nominal"[, "mrac"])``; ``sigma_hat`` is
    NaN for trackers without it.  ``metrics`` holds, per tracker, the tracking
    metrics (max and final ``||q_i - q_i^id||``, peak ``|u|``, control effort) and
    the final coordination metrics, beside the ideal network's, and the
    deviations ``|metric(real) - metric(ideal)|`` at the final time.  The
    coordination metrics over time are in the dataset, not in ``metrics``:
    ``metric_<name>`` with dimensions ``(tracker, time)`` for the real agents and
    ``metric_<name>_ideal`` with dimension ``time`` for the ideal network.
    ``extra["animation"]`` is the handle of the animation's GIF
    (:func:`~l1coord.plotting.framework.animation_gif`), submitted as soon as
    the animated tracker has run: within
    :func:`~l1coord.plotting.workers.render_workers` a worker process draws it
    while the other trackers run; otherwise it is drawn when the figures are.
    """
    import xarray as xr

    T_s, h, rec = _steps(values)
    trackers = _trackers(values, setup.agents)
    n = len(setup.agents)
    offs = np.zeros((n, 2)) if setup.offsets is None else np.asarray(setup.offsets, float)
    models = network_models(values)
    results = {}
    who = values["animation_tracker"] if values["animation_tracker"] in trackers else "l1"
    animation = None
    for i, (name, tracker) in enumerate(trackers.items()):
        fw = Framework(
            law=setup.law,
            topology=setup.topology,
            agents=setup.agents,
            tracker=tracker,
            q0=setup.q0,
            p0=setup.p0,
            K_q=values["K_q"],
            leader=setup.leader,
            **models,
        )
        step = None if progress is None else _share(progress, i, len(trackers))
        simulate = _SIMULATOR.get()
        options = {}
        if simulate is None:
            simulate = simulate_framework
            if len(trackers) > 1:  # one compiled loop for every tracker of the scenario
                options["compile_with"] = tuple(trackers.values())
        results[name] = simulate(
            fw,
            t_final=values["t_final"],
            h=h,
            record_every=rec,
            throw=False,
            progress=step,
            input_delay=values["input_delay"],
            ideal_every=int(values.get("ideal_every", 1)),
            parallel={"auto": None, "on": True, "off": False}[values.get("parallel", "auto")],
            **options,
        )
        if name == who:  # a figure worker, if there is one, draws it while the others run
            animation = _start_animation(spec, values, setup, results, who, offs)
    n_t = max(r.time.shape[0] for r in results.values())
    time = next(r.time for r in results.values() if r.time.shape[0] == n_t)
    names = list(results)

    def stack(get):
        return np.stack([_pad(get(results[k]), n_t) for k in names])

    q = stack(lambda r: r.q + offs)
    v = stack(lambda r: r.v)
    qi = stack(lambda r: r.q_ideal + offs)
    pi = stack(lambda r: r.p_ideal)
    u = stack(lambda r: r.u)
    ys = stack(lambda r: r.y_star)
    sig = stack(
        lambda r: r.signals["sigma_hat"] if "sigma_hat" in r.signals else np.full(r.u.shape, np.nan)
    )
    err = np.linalg.norm(q - qi, axis=-1)
    AX = ("tracker", "time", "agent", "axis")
    data = {
        "q": (AX, q, {"units": "m", "long_name": "real position"}),
        "v": (AX, v, {"units": "m/s", "long_name": "real velocity"}),
        "q_ideal": (AX, qi, {"units": "m", "long_name": "ideal position"}),
        "p_ideal": (AX, pi, {"units": "m/s", "long_name": "ideal velocity"}),
        "u": (AX, u, {"units": "1", "long_name": "control"}),
        "y_star": (AX, ys, {"units": "m/s", "long_name": "tracking reference y*"}),
        "sigma_hat": (
            AX,
            sig,
            {"units": "m/s^2", "long_name": "L1 estimate sigma_hat (NaN for trackers without it)"},
        ),
        "tracking_error": (
            ("tracker", "time", "agent"),
            err,
            {"units": "m", "long_name": "||q_i - q_i^id||"},
        ),
    }
    lq = lp = None
    if setup.leader is not None:
        ref = results["l1"]
        lq = _pad(ref.leader[:, :2], n_t)
        lp = _pad(ref.leader[:, 2:4], n_t)
        data["q_leader"] = (("time", "axis"), lq, {"units": "m", "long_name": "leader position"})
        data["p_leader"] = (("time", "axis"), lp, {"units": "m/s", "long_name": "leader velocity"})
    status, message = "success", ""
    for k in names:
        if results[k].status != "success" and status == "success":
            status, message = results[k].status, f"tracker {k!r}: {results[k].message}"
    imperfect = any(models[k] is not None for k in ("comm", "sensors", "actuators"))
    imperfect = imperfect or models["exchange"] != "ideal" or values["input_delay"] is not None
    if imperfect:
        # the perfect network's ideal trajectory (the framework's perfect loop runs the
        # ideal-only integrator bit for bit)
        from ..cooperative import simulate_ideal

        perfect = simulate_ideal(
            setup.law,
            setup.q0,
            setup.p0,
            topology=setup.topology,
            t_final=values["t_final"],
            h=h,
            leader=setup.leader,
            record_every=rec,
            throw=False,
        )
        qp = _pad(perfect.q, n_t) + offs
        data["q_perfect"] = (
            ("time", "agent", "axis"),
            qp,
            {"units": "m", "long_name": "ideal position over the perfect network"},
        )
    # agents lost during a run (an agent process that died, l1coord.distributed): the
    # metrics cover the agents that ran to the end under every tracker
    alive = np.ones(n, bool)
    for r in results.values():
        if r.attrs.get("alive") is not None:
            alive &= np.asarray(r.attrs["alive"], bool)
    keep = np.flatnonzero(alive)
    subset = not alive.all() and "agents" in inspect.signature(setup.series).parameters

    def evaluate(qq, vv):
        if subset:
            return setup.series(time, qq[:, keep], vv[:, keep], lq, lp, agents=keep)
        return setup.series(time, qq, vv, lq, lp)

    ideal_series = evaluate(qi[0], pi[0])
    series = {name: {"ideal": arr} for name, arr in ideal_series.items()}
    for ti, k in enumerate(names):
        for name, arr in evaluate(q[ti], v[ti]).items():
            series[name][k] = arr
    for name, by in series.items():
        data[f"metric_{name}"] = (
            ("tracker", "time"),
            np.stack([np.asarray(by[k], dtype=float) for k in names]),
            {"long_name": f"{name} of the real agents"},
        )
        data[f"metric_{name}_ideal"] = (
            ("time",),
            np.asarray(by["ideal"], dtype=float),
            {"long_name": f"{name} of the ideal network"},
        )
    ds = xr.Dataset(
        data,
        coords={
            "tracker": names,
            "time": ("time", time, {"units": "s"}),
            "agent": np.arange(n),
            "axis": ["x", "y"],
        },
    )
    ds.attrs = {
        "scenario": spec.id,
        "seed": -1 if seed is None else int(seed),
        "parameters": json.dumps(
            {k: (list(v) if isinstance(v, tuple) else v) for k, v in values.items()}
        ),
        "status": status,
        "message": message,
        "agents": json.dumps([type(a).__name__ for a in setup.agents]),
        "ideal_reference": "q_ideal and p_ideal are the same under every tracker",
        **{
            k: (json.dumps(v) if isinstance(v, (dict, list, tuple)) else v)
            for k, v in (setup.attrs or {}).items()
        },
    }

    coordination = {"ideal": _summary({m: s["ideal"] for m, s in series.items()})}
    tracking, deviation = {}, {}
    for k in names:
        coordination[k] = _summary({m: s[k] for m, s in series.items()})
        deviation[k] = {
            m: abs(coordination[k][m] - coordination["ideal"][m]) for m in coordination["ideal"]
        }
        r = results[k]
        e = r.tracking_error()[:, keep]
        tracking[k] = {
            "status": r.status,
            "message": r.message,
            "max_tracking_error": float(np.max(e)) if e.size else float("nan"),
            "final_tracking_error": float(np.max(e[-1])) if e.size else float("nan"),
            "peak_abs_u": float(np.max(peak_abs(r.time, r.u.reshape(r.time.size, -1))))
            if r.time.size
            else float("nan"),
            "control_effort": float(np.sum(control_effort(r.time, r.u.reshape(r.time.size, -1))))
            if r.time.size > 1
            else float("nan"),
        }
        if "network" in r.attrs:
            tracking[k]["network"] = network_summary(r.attrs["network"])
    if imperfect:
        # coordination error: max_i ||q_i - q_i^perfect|| of the real agents (and of the
        # ideal agents over the imperfect network) against the perfect network's run
        def against_perfect(x):
            e = np.linalg.norm(x[:, keep] - qp[:, keep], axis=-1).max(axis=-1)
            ok = e[np.isfinite(e)]
            return {
                "final": float(e[-1]) if np.isfinite(e[-1]) else float("nan"),
                "max": float(ok.max()) if ok.size else float("nan"),
            }

        coord_err = {"ideal": against_perfect(qi[0])}
        coord_err.update({k: against_perfect(q[ti]) for ti, k in enumerate(names)})
    metrics = {
        "trackers": names,
        "mrac": (
            "run: every agent is affine in u"
            if "mrac" in names
            else "skipped: the group has agents that are not affine in u (MRAC needs a "
            "regressor form)"
        ),
        "tracking": tracking,
        "coordination": coordination,
        "coordination_deviation_from_ideal": deviation,
        **({"coordination_error_vs_perfect_network": coord_err} if imperfect else {}),
        **(
            {
                "lost_agents": {
                    k: {
                        str(a): float(t)
                        for a, t in enumerate(r.attrs.get("dropped_at", np.full(n, np.nan)))
                        if not alive[a] and np.isfinite(t)
                    }
                    for k, r in results.items()
                },
                "metrics_cover_agents": keep.tolist() if subset else list(range(n)),
            }
            if not alive.all()
            else {}
        ),
        "sampled_parameters": {u_.name: values[u_.name] for u_ in spec.uncertain},
        "agent_seed": agent_seed(values, seed),
    }
    timing = {
        "compile_s": sum(r.attrs["timing"]["compile_s"] for r in results.values()),
        "simulate_s": sum(r.attrs["timing"]["simulate_s"] for r in results.values()),
        "per_tracker": {k: dict(r.attrs["timing"]) for k, r in results.items()},
    }
    extra = {
        "series": series,
        "adjacency": setup.adjacency,
        "radius": setup.radius,
        "values": values,
        "animation": animation,
    }
    return ScenarioOutcome(
        spec=spec,
        seed=seed,
        dataset=ds,
        metrics=metrics,
        status=status,
        message=message,
        timing=timing,
        extra=extra,
    )


# ---------------------------------------------------------------------------- metrics
def network_summary(stats: dict) -> dict:
    """The network metrics of one run (:func:`l1coord.framework.network.network_stats`):
    delivery ratio, messages sent, dropped (lost or expired) per link (mean and largest),
    stale arrivals, and the mean and worst age of information [s]."""
    sent = np.asarray(stats["sent"])
    used = sent > 0
    dropped = np.asarray(stats["lost"]) + np.asarray(stats["expired"])
    return {
        "delivery_ratio": float(stats["delivery_ratio"]),
        "messages_sent": int(sent.sum()),
        "links": int(used.sum()),
        "dropped_per_link_mean": float(dropped[used].mean()) if used.any() else 0.0,
        "dropped_per_link_max": int(dropped[used].max()) if used.any() else 0,
        "stale": int(np.asarray(stats["stale"]).sum()),
        "mean_age_of_information": float(stats["mean_age_total"]),
        "worst_age_of_information": float(stats["max_age_total"]),
    }


def edge_deviation_energy(q: ArrayLike, edges: np.ndarray, d: float) -> np.ndarray:
    """Deviation energy on a fixed graph,
    ``E = 1/(|E| + 1) sum_({i,j} in E) (||q_j - q_i|| - d)^2``.

    The deviation energy of Olfati-Saber (2006), eq. (7), with ``E`` the fixed graph's
    unordered edges instead of the proximity pairs.

    Parameters
    ----------
    q : (T, N, dim) ndarray
    edges : (E, 2) int ndarray
        Unordered edges ``i < j``.
    d : float
    """
    q = np.asarray(q, dtype=float)
    dist = np.linalg.norm(q[:, edges[:, 1]] - q[:, edges[:, 0]], axis=-1)
    return ((dist - d) ** 2).sum(axis=1) / (edges.shape[0] + 1)


# ----------------------------------------------------------------------------- checks
def failed_checks(outcome: ScenarioOutcome) -> list | None:
    """The one failing check of a run that did not complete, else ``None``."""
    if outcome.status not in ("success", "degraded") or not outcome.metrics:
        return [
            ("run completes under every tracker", f"{outcome.status}: {outcome.message}", False)
        ]
    return None


def tracking_checks(
    outcome: ScenarioOutcome, *, l1_bound: float, ratio: float = 3.0
) -> list[tuple[str, str, bool]]:
    """L1 keeps every agent near its ideal agent; the nominal baseline does measurably worse."""
    tr = outcome.metrics["tracking"]
    l1 = tr["l1"]["final_tracking_error"]
    nom = tr["nominal"]["final_tracking_error"]
    out = [
        check(f"L1: final max_i ||q_i - q_i^id|| below {l1_bound} m", l1, l1 < l1_bound),
        check(
            f"nominal: final max_i ||q_i - q_i^id|| at least {ratio}x the L1 value",
            nom / max(l1, 1e-300),
            nom >= ratio * l1,
            ".3g",
        ),
    ]
    if "mrac" in tr:
        m = tr["mrac"]["final_tracking_error"]
        out.append(check("MRAC completes with a bounded tracking error (< 1 m)", m, m < 1.0))
    return out


def deviation_checks(
    outcome: ScenarioOutcome, tolerances: dict, degrade: dict
) -> list[tuple[str, str, bool]]:
    """Coordination under L1 within ``tolerances`` of the ideal network's; nominal beyond
    ``degrade``.

    ``tolerances`` and ``degrade`` map metric names (final values) to absolute
    thresholds.
    """
    dev = outcome.metrics["coordination_deviation_from_ideal"]
    out = []
    for name, tol in tolerances.items():
        out.append(
            check(
                f"L1: final {name} within {tol:g} of the ideal network's",
                dev["l1"][name],
                dev["l1"][name] <= tol,
            )
        )
    for name, thr in degrade.items():
        out.append(
            check(
                f"nominal: final {name} differs from the ideal network's by more than {thr:g}",
                dev["nominal"][name],
                dev["nominal"][name] > thr,
            )
        )
    return out
