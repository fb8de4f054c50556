"""The chapter-5 framework: an ideal network plus one tracker per real agent.

Ideal agents ``q_i^id' = p_i^id``, ``p_i^id' = u_i^c`` run a cooperative law of
:mod:`l1coord.cooperative` and exchange **only ideal states**, through one
topology object.  Each real agent (uncertain, nonlinear, possibly
heterogeneous: :mod:`l1coord.models.agents`) is driven by its tracker to follow
its ideal agent: the tracker receives ``y* = p^id + K_q (q^id - q)`` and
``y*' = u^c + K_q (p^id - v)`` (our construction of the L1 adaptive law of section
5.2.2).  The ideal network never reads
a real state, so its trajectory is the ideal-only run of the same law
(``l1coord.cooperative.simulate_ideal``), bit for bit.

Everything -- the law, the neighbour search, every agent and every tracker --
runs in one compiled loop (:mod:`l1coord.framework.template`), cached on disk.
The exchange happens in one place of that loop (step 1); an imperfect network
(:mod:`l1coord.framework.network`: delay, jitter, loss, broadcast period), sensor
noise and actuator limits are settings of the same loop (``Framework(comm=...,
sensors=..., actuators=..., exchange=...)``).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._budget import check_recording, check_steps
from .._validate import as_array, positive, positive_int, progress_callback, steps_per
from ..cooperative.base import CooperativeLaw, UserLaw
from ..cooperative.flocking import check_states
from ..cooperative.ideal import (
    EULER,
    RK4,
    Network,
    _leader_array,
    _leader_at_py,
    _skin,
    network,
    network_kernels,
)
from ..errors import (
    ParameterTypeError,
    ShapeError,
    SimulationError,
    ValidationError,
    describe,
)
from ..models.agents import AbstractAgent
from ..sim.codegen import (
    Kernel,
    compile_loop,
    first_call,
    runtime_error,
    trial_call,
    user_kernels,
)
from ..sim.driver import chunks, sample_steps, topology_segments, warm_up
from ..sim.result import SimulationResult, Status, versions
from . import network as _nw
from .network import ActuatorModel, CommModel, Imperfections, SensorModel
from .template import PARALLEL_MIN_AGENTS, framework_kernels, loop_source
from .workspace import AgentState, DelayLine, IdealState, Recorder, Steps

__all__ = ["Framework", "FrameworkResult", "simulate_framework"]


@dataclass(frozen=True, eq=False)
class Framework:
    """An ideal network, the real agents and their tracker design.

    Parameters
    ----------
    law
        A cooperative law of :mod:`l1coord.cooperative` (runs on ideal states).
    topology : FixedTopology, ProximityTopology or SwitchingTopology
        The one graph object through which ideal states are exchanged.
    agents : sequence of AbstractAgent
        One real agent per ideal agent; kinds and parameters may differ.
    tracker
        A tracker design (:class:`l1coord.framework.L1Tracker`,
        :class:`~l1coord.framework.NominalTracker`, ...): ``controller_for(agent)``.
    q0, p0 : (N, dim) array_like
        Initial ideal positions and velocities.
    x0 : (N, n_states) array_like, optional
        Initial real states ``(q, v, z)``; by default ``q = q0``, ``v = p0``, ``z = 0``.
    K_q : float
        Position gain of the tracking reference ``y*`` (our choice, section 5.2.2).
    leader : array_like, optional
        Virtual leader ``[q_r, p_r(, a_r)]`` at ``t = 0``.
    comm : CommModel, optional
        The network on every link (:mod:`l1coord.framework.network`); ``None``
        (default): the perfect network.
    sensors : SensorModel, optional
        Measurement noise of the trackers; ``None``: exact measurements.
    actuators : ActuatorModel, optional
        Saturation and rate limits of the real agents' inputs; ``None``: none.
    exchange : {"ideal", "real"}
        What the agents exchange and the law reads: their ideal states (the
        framework's design, default), or their measured real states; the law's
        command then drives each agent's ideal agent (its local reference model),
        which its tracker follows.  ``"real"`` always runs the sampled network
        (:mod:`l1coord.framework.network`), with ``comm``'s settings or a perfect
        one's.
    """

    law: Any
    topology: Any
    agents: tuple
    tracker: Any
    q0: np.ndarray
    p0: np.ndarray
    x0: np.ndarray | None = None
    K_q: float = 2.0
    leader: np.ndarray | None = None
    comm: CommModel | None = None
    sensors: SensorModel | None = None
    actuators: ActuatorModel | None = None
    exchange: str = "ideal"

    def __post_init__(self):
        agents = tuple(self.agents)
        if not agents or not all(isinstance(a, AbstractAgent) for a in agents):
            raise ParameterTypeError(
                describe("agents", "a non-empty sequence of l1coord agent models", self.agents)
            )
        q, p = check_states(self.q0, self.p0)
        n, dim = q.shape
        if len(agents) != n:
            raise ShapeError(describe("agents", f"{n} agents (one per ideal agent)", len(agents)))
        if any(a.dim != dim for a in agents):
            raise ShapeError(
                describe("agents", f"agents moving in R^{dim}", sorted({a.dim for a in agents}))
            )
        if not isinstance(self.law, CooperativeLaw):
            raise ParameterTypeError(
                describe(
                    "law",
                    "a cooperative law of l1coord.cooperative (or a UserLaw)",
                    type(self.law).__name__,
                )
            )
        self.law.validate(q, p, self.topology)
        if not hasattr(self.tracker, "controller_for"):
            raise ParameterTypeError(
                describe(
                    "tracker",
                    "a tracker design (L1Tracker, NominalTracker, MRACTracker)",
                    self.tracker,
                )
            )
        nx = max(a.n_states for a in agents)
        if self.x0 is None:
            x0 = np.zeros((n, nx))
            x0[:, :dim] = q
            x0[:, dim : 2 * dim] = p
        else:
            x0 = as_array("x0", self.x0, shape=(n, None))
            if x0.shape[1] != nx:
                raise ShapeError(describe("x0", f"shape ({n}, {nx})", x0.shape))
        positive("K_q", self.K_q)
        for name, cls in (
            ("comm", CommModel),
            ("sensors", SensorModel),
            ("actuators", ActuatorModel),
        ):
            v = getattr(self, name)
            if v is not None and not isinstance(v, cls):
                raise ParameterTypeError(describe(name, f"a {cls.__name__} or None", v))
        if self.exchange not in ("ideal", "real"):
            raise ValidationError(describe("exchange", "'ideal' or 'real'", self.exchange))
        object.__setattr__(self, "agents", agents)
        object.__setattr__(self, "q0", q)
        object.__setattr__(self, "p0", p)
        object.__setattr__(self, "x0", np.array(x0))
        object.__setattr__(self, "leader", _leader_array(self.leader, dim))

    @property
    def n_agents(self) -> int:
        return self.q0.shape[0]

    @property
    def dim(self) -> int:
        return self.q0.shape[1]


@dataclass(frozen=True, eq=False)
class FrameworkResult(SimulationResult):
    """Recorded trajectory of a framework run: a
    :class:`~l1coord.sim.SimulationResult` with the framework's signals.

    Signals, time first, then agent, then axis or state: ``q_ideal``, ``p_ideal``
    (T, N, dim); ``x`` (T, N, n_states) with its parts ``q = x[..., :dim]`` and
    ``v = x[..., dim:2 dim]``; ``u`` (T, N, dim); ``y_star``, ``y_star_dot``
    (T, N, dim); the leader ``q_leader``, ``p_leader``, ``a_leader`` (T, dim); and
    the tracker's signals (``sigma_hat``, ...).  Each is also an attribute
    (``res.q_ideal``); :meth:`~l1coord.sim.result.SimulationResult.to_xarray` and
    :meth:`~l1coord.sim.result.SimulationResult.save` give the dataset with
    dimensions ``(time, agent, axis)`` (and ``state``).
    """

    @property
    def dim(self) -> int:
        return self.signals["q_ideal"].shape[2]

    q_ideal = property(lambda self: self.signals["q_ideal"], doc="Ideal positions (T, N, dim).")
    p_ideal = property(lambda self: self.signals["p_ideal"], doc="Ideal velocities (T, N, dim).")
    x = property(lambda self: self.signals["x"], doc="Real states (T, N, n_states).")
    u = property(lambda self: self.signals["u"], doc="Trackers' controls (T, N, dim).")
    q = property(lambda self: self.signals["q"], doc="Real positions (T, N, dim).")
    v = property(lambda self: self.signals["v"], doc="Real velocities (T, N, dim).")
    y_star = property(lambda self: self.signals["y_star"], doc="Tracking reference y*.")
    y_star_dot = property(lambda self: self.signals["y_star_dot"], doc="Its derivative.")

    @property
    def leader(self) -> np.ndarray:
        """``[q_r, p_r, a_r]`` at the recorded times, (T, 3 dim)."""
        return np.concatenate(
            [self.signals[k] for k in ("q_leader", "p_leader", "a_leader")], axis=1
        )

    def tracking_error(self) -> np.ndarray:
        """``||q_i - q_i^id||`` per time and agent, shape (T, N)."""
        return np.linalg.norm(self.q - self.q_ideal, axis=-1)


_FRAMEWORK_UNITS = {
    "q": ("m", "real position"),
    "v": ("m/s", "real velocity"),
    "q_ideal": ("m", "ideal position"),
    "p_ideal": ("m/s", "ideal velocity"),
    "u": ("1", "control"),
    "x": ("1", "real agent state"),
    "y_star": ("m/s", "tracking reference y*"),
    "y_star_dot": ("m/s^2", "derivative of the tracking reference"),
    "q_leader": ("m", "leader position"),
    "p_leader": ("m/s", "leader velocity"),
    "a_leader": ("m/s^2", "leader acceleration"),
}


def _neighbourhood_law(law) -> bool:
    """Whether ``law``'s row ``i`` reads only rows ``i`` and its neighbours' and no
    per-agent parameter, so that the imperfect network may evaluate it on each agent's
    neighbourhood alone (the library's consensus and flocking laws)."""
    from ..cooperative import flocking
    from ..cooperative.consensus import consensus_accel

    known = {
        consensus_accel,
        flocking.flocking_alpha_accel,
        flocking.flocking_gamma_accel,
        flocking.flocking_beta_accel,
        flocking.flocking_fixed_accel,
    }
    return not isinstance(law, UserLaw) and getattr(type(law), "kernel", None) in known


def _law_kernels(law, comm: bool, skin: float = 0.0, n_agents: int | None = None) -> dict:
    """The law's kernels (``skin``: the proximity topology's Verlet skin; ``n_agents``
    chooses the neighbour search, :func:`~l1coord.cooperative.ideal.network_kernels`);
    over an imperfect network a proximity law's row-wise kernel (each agent's view
    differs, so no pair is evaluated once for both agents)."""
    kernels = network_kernels(law, skin, n_agents=n_agents)
    if comm and law.proximity_radius is not None and getattr(type(law), "kernel", None):
        kernels["law_accel"] = Kernel(
            func=type(law).kernel, role=f"cooperative law {type(law).__name__}"
        )
    return kernels


def _loop(
    fw: Framework,
    family: list,
    delay: bool,
    comm: bool = False,
    noise: bool = False,
    limits: bool = False,
    parallel: bool = False,
):
    """The compiled module of ``fw``'s loop, its kernels, and each agent's kind index.

    ``family``: the first agent's controller of each tracker the loop is compiled for
    (:func:`_tracker_family`); the loop runs any of them (``Steps.tracker``).
    The loop's per-agent sections count references
    (:func:`~l1coord.framework.template.loop_source`) unless every kernel they inline
    is one of the library's (:func:`_uncounted`).
    """
    kinds: list = []
    derivatives: list[Kernel] = []
    kind_of = []
    for a in fw.agents:
        kern = a.derivative_kernel()
        key = (
            getattr(kern.func, "__module__", ""),
            getattr(kern.func, "__qualname__", ""),
            id(kern.func),
        )
        if key not in kinds:
            kinds.append(key)
            derivatives.append(kern)
        kind_of.append(kinds.index(key))
    nx = fw.x0.shape[1]
    own = [c.kernels() for c in family]
    kernels = framework_kernels(
        derivatives,
        own,
        _law_kernels(fw.law, comm, _skin(fw.topology), fw.n_agents),
        nx,
        delay,
        comm=comm,
        noise=noise,
        limits=limits,
    )
    name = "framework_" + "_".join(type(c).__name__.lower() for c in family)
    name += "_delayed" if delay else ""
    name += "_comm" if comm else ""
    name += "_noisy" if noise else ""
    name += "_limited" if limits else ""
    name += "_parallel" if parallel else ""
    counted = not _uncounted(derivatives, family, own)
    name += "_counted" if counted else ""
    module = compile_loop(loop_source(parallel, counted), kernels, name=name)
    return module, np.array(kind_of, dtype=np.int64), kernels


def _uncounted(derivatives: list[Kernel], family: list, own: list[dict]) -> bool:
    """Whether the loop's per-agent sections may run without reference counting: every
    agent kernel is a library function written in place into its arguments, and every
    tracker is a library controller with such kernels (``own``: each one's
    ``kernels()``).  Those allocate nothing (code that did would not compile in a section
    that counts nothing); a user's agent kernel or controller keeps the counted
    sections."""

    def library(obj) -> bool:
        return getattr(obj, "__module__", "").startswith("l1coord.")

    def in_place(kern, source_too: bool) -> bool:
        if kern.returns is not None:
            return False
        if kern.source is not None:
            return source_too
        return library(getattr(kern.func, "py_func", kern.func))

    if not all(in_place(k, False) for k in derivatives):
        return False
    for controller, kernels in zip(family, own):
        if not library(type(controller)):
            return False
        if not all(in_place(k, True) for k in kernels.values()):
            return False
    return True


def _signatures(kernels) -> dict:
    """Argument types of the user kernels a framework loop may hold, for ``diagnose``."""
    from numba import float64, int64

    v, m2, i1 = float64[::1], float64[:, ::1], int64[::1]
    sigs = {a: (float64, v, v, v, v) for a in kernels if a.startswith("agent_f")}
    sigs["law_user"] = (float64, m2, m2, v, i1, i1, v, v, m2)
    return sigs


def _controller_keys(controllers) -> list:
    """One key per controller, equal for controllers of equal state (their pickle), so
    that a group of many agents with a few distinct nominal models is packed and
    compared once per distinct controller; a controller that cannot be pickled is its
    own key."""
    import pickle

    keys = []
    for c in controllers:
        try:
            keys.append((type(c), pickle.dumps(c, protocol=pickle.HIGHEST_PROTOCOL)))
        except Exception:
            keys.append(("id", id(c)))
    return keys


def _packs(controllers, h: float) -> np.ndarray:
    """The controllers' ``pack(h)`` rows, each distinct controller packed once."""
    done: dict = {}
    rows = []
    for key, c in zip(_controller_keys(controllers), controllers):
        if key not in done:
            done[key] = np.asarray(c.pack(h), float)
        rows.append(done[key])
    return np.ascontiguousarray(np.stack(rows))


def _structure(controller) -> dict:
    kernels = controller.kernels()
    return {
        alias: (getattr(k.func, "py_func", k.func), k.source, dict(k.constants or {}), k.uses)
        for alias, k in kernels.items()
    }


def _check_one_structure(controllers) -> None:
    """Refuse trackers whose compiled form differs between agents.

    The loop is compiled once with the first agent's controller kernels and their
    structural constants (sizes, and flags such as a diagonal input matrix); an
    agent whose controller needs other constants would silently run the first
    one's code path.
    """
    keys = _controller_keys(controllers)
    first = _structure(controllers[0])
    seen = {keys[0]}
    for i, c in enumerate(controllers[1:], start=1):
        if keys[i] in seen:  # the state of a controller already compared
            continue
        seen.add(keys[i])
        other = _structure(c)
        if other == first:
            continue
        diff = set()
        for alias in set(first) | set(other):
            a, b = first.get(alias), other.get(alias)
            if a is None or b is None or a[:2] != b[:2]:
                diff.add(alias)  # a kernel of its own
            else:  # the same kernel: which baked constants differ
                diff.update(k for k in a[2].keys() | b[2].keys() if a[2].get(k) != b[2].get(k))
        diff = sorted(diff)
        raise ValidationError(
            describe(
                "tracker",
                "controllers of one compiled structure for every agent (the same kernels, "
                "sizes and structural flags as agent 0's)",
                f"agent {i}'s controller differs in {', '.join(diff) or 'its kernels'}",
                hint="give the agents nominal models of one structure, or run the groups "
                "as separate frameworks",
            )
        )


def _trial_agents(agents, X, PP) -> None:
    """One plain-Python call of each user agent function (see ``sim.engine._trial``)."""
    seen = set()
    for i, a in enumerate(agents):
        kern = a.derivative_kernel()
        if id(kern.func) in seen or not user_kernels({"f": kern}):
            continue
        seen.add(id(kern.func))
        n = a.n_states
        trial_call(
            kern,
            (0.0, X[i].copy(), np.zeros(a.dim), PP[i].copy()),
            np.zeros(n),
            out_name=f"dx (n_states = {n})",
            must_fill=True,
        )


def _passive_threads() -> None:
    """Let idle OpenMP threads sleep instead of spinning, unless the user chose otherwise.

    The parallel loop meets its threads three times a step.  With OpenMP's default
    (spinning), a thread that waits for one the operating system has descheduled
    (cores shared with other work) burns its core meanwhile: on a loaded two-core
    machine, runs of 1,000 agents took 5 to 10 times the serial loop's time, and
    as long as the serial loop with passive waiting.  It takes effect when Numba
    first starts its threads in the process (set ``OMP_WAIT_POLICY`` before that
    to choose otherwise).
    """
    import os

    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def simulate_framework(
    framework: Framework,
    *,
    t_final: float,
    h: float,
    ideal_method: str = "rk4",
    ideal_every: int = 1,
    record_every: int = 1,
    divergence_bound: float = 1e6,
    throw: bool = True,
    progress=None,
    input_delay: float | None = None,
    max_memory: int | str | None = None,
    parallel: bool | None = None,
    compile_with=None,
) -> FrameworkResult:
    """Run the framework: ideal network, real agents and trackers in one compiled loop.

    Parameters
    ----------
    framework : Framework
    t_final, h : float
        Horizon and fixed step (the tracker's ``T_s`` must be a multiple of ``h``;
        a switching topology's times too).
    ideal_method : {"rk4", "euler"}
        Integrator of the ideal network (the same as the ideal-only run's).
    ideal_every : int
        Multirate: the ideal network steps by ``H = ideal_every * h`` (its states at
        multiples of ``H`` are then the ideal-only run's with step ``H``) and the
        trackers read it at every ``h`` by cubic Hermite interpolation.  ``1``
        (default) is the single-rate loop.  ``t_final`` and a switching topology's
        times must then be multiples of ``H``.
    record_every : int
    divergence_bound : float
        A real state that is not finite or exceeds this stops the run (``diverged``).
    throw : bool
        Raise on divergence or an ideal collision instead of returning the status.
    progress : callable, optional
        Called as ``progress(done, total)`` with the steps done out of ``total``
        after each chunk of steps.  ``None`` (default): silent.
    input_delay : float, optional
        Delay ``tau >= 0`` [s] between every tracker's output and its agent's input
        (the delay line of :func:`l1coord.sim.simulate`; ``None``: no delay line).
        The recorded ``u`` is the trackers' output, before the delay.
    max_memory : int or str, optional
        Budget for the recorded signals, in bytes or as ``"8G"``; a run that
        would record more is refused before allocating (default: half the
        available memory; see ``l1coord._budget``).
    parallel : bool, optional
        Run the per-agent work (trackers, agent steps) on all Numba threads
        (:mod:`l1coord.framework.template`; the results are the serial loop's, bit
        for bit, for any number of threads).  ``None`` (default): from
        :data:`~l1coord.framework.template.PARALLEL_MIN_AGENTS` agents when Numba
        has more than one thread.  The two loops are separate compiled modules.
    compile_with : sequence of trackers, optional
        Trackers to compile into one loop with the framework's own (which must be
        among them): the runs of the same framework under each of them then share
        one compiled loop, which dispatches on the tracker at run time, instead of
        compiling one loop per tracker.  The results are those of the tracker's own
        loop, bit for bit.  Each tracker's own loop is a few per cent faster (the
        shared loop branches on the tracker for every agent), and a run without
        ``compile_with`` compiles only its own tracker.
    """
    return _simulate_framework(
        framework,
        t_final=t_final,
        h=h,
        ideal_method=ideal_method,
        ideal_every=ideal_every,
        record_every=record_every,
        divergence_bound=divergence_bound,
        throw=throw,
        progress=progress,
        input_delay=input_delay,
        max_memory=max_memory,
        parallel=parallel,
        compile_with=compile_with,
    )


def _tracker_family(fw: Framework, compile_with, c0) -> tuple[list, int]:
    """The first agent's controllers of the trackers of ``compile_with`` and the index of
    ``fw.tracker`` among them (``[c0]``, 0 without ``compile_with``)."""
    if compile_with is None:
        return [c0], 0
    if isinstance(compile_with, str) or not isinstance(compile_with, list | tuple):
        raise ParameterTypeError(
            describe("compile_with", "a list or tuple of trackers", compile_with)
        )
    trackers = list(compile_with)
    for t in trackers:
        if not hasattr(t, "controller_for"):
            raise ParameterTypeError(
                describe("compile_with", "trackers (L1Tracker, NominalTracker, ...)", t)
            )
    if fw.tracker not in trackers:
        raise ValidationError(
            describe("compile_with", f"trackers including the framework's {fw.tracker!r}", trackers)
        )
    tk = trackers.index(fw.tracker)
    family = [c0 if j == tk else t.controller_for(fw.agents[0]) for j, t in enumerate(trackers)]
    return family, tk


def _exchange_pieces(comm, start: int, stop: int) -> list[tuple[int, int]]:
    """The pieces ``[a, b)`` of the steps ``[start, stop)`` between the broadcast steps of
    any agent (``k = off_j (mod n_c)``): an exchange runs before each piece."""
    ticks = {start}
    for o in {int(v) for v in comm.off}:
        first = o if o >= start else o + -(-(start - o) // comm.n_c) * comm.n_c
        ticks.update(range(first, stop, comm.n_c))
    bounds = sorted(t for t in ticks if t < stop)
    return list(zip(bounds, bounds[1:] + [stop]))


def _simulate_framework(
    framework: Framework,
    *,
    t_final: float,
    h: float,
    ideal_method: str = "rk4",
    ideal_every: int = 1,
    record_every: int = 1,
    divergence_bound: float = 1e6,
    throw: bool = True,
    progress=None,
    input_delay: float | None = None,
    max_memory: int | str | None = None,
    parallel: bool | None = None,
    exchange=None,
    compile_with=None,
) -> FrameworkResult:
    """:func:`simulate_framework`, with an optional ``exchange``: the loop then steps only
    the agents of ``exchange.modes`` 1 (the values of ``CommState.HOST``) and calls
    ``exchange.at(k, ideal, comm, net)`` before the steps from each broadcast step ``k`` of any
    agent; the exchange publishes the hosted agents' ideal states and writes the other
    agents' received ones into the network's buffers, and returns ``False`` to end the
    run there (:mod:`l1coord.distributed`)."""
    if not isinstance(framework, Framework):
        raise ParameterTypeError(describe("framework", "a Framework", framework))
    h = positive("h", h)
    check_steps("t_final", positive("t_final", t_final), h)
    n_steps = steps_per("t_final", t_final, h)
    record_every = positive_int("record_every", record_every)
    ideal_every = positive_int("ideal_every", ideal_every)
    if n_steps % ideal_every:
        raise ValidationError(
            describe("ideal_every", f"a divisor of the {n_steps} steps of the horizon", ideal_every)
        )
    divergence_bound = positive("divergence_bound", divergence_bound)
    progress = progress_callback("progress", progress)
    if parallel is not None and not isinstance(parallel, bool):
        raise ParameterTypeError(describe("parallel", "True, False or None", parallel))
    methods = {"rk4": RK4, "euler": EULER}
    if ideal_method not in methods:
        raise ValidationError(describe("ideal_method", "'rk4' or 'euler'", ideal_method))
    fw = framework
    n, d = fw.n_agents, fw.dim
    controllers = [fw.tracker.controller_for(a) for a in fw.agents]
    c0 = controllers[0]
    T_s = getattr(c0, "T_s", None)
    n_sample = sample_steps(T_s, h)
    for c in controllers:
        if c.n_ref != 2 * d or c.n_inputs != d:
            raise ShapeError(
                describe(
                    "tracker",
                    f"controllers with {d} inputs and a {2 * d}-element trajectory reference",
                    (c.n_inputs, c.n_ref),
                )
            )
    _check_one_structure(controllers)
    family, tracker_index = _tracker_family(fw, compile_with, c0)
    segments = topology_segments(fw.law, fw.topology, n_steps, h)
    if any(s % ideal_every for s, _, _ in segments):
        raise ValidationError(
            describe(
                "ideal_every",
                "a step H = ideal_every * h dividing every switching time of the topology",
                ideal_every,
            )
        )

    from ..sim.engine import _input_delays
    from ..sim.templates import delay_steps

    taus = _input_delays(input_delay, 1)
    nx = fw.x0.shape[1]
    n_rec = n_steps // record_every + 1
    check_recording(
        n_rec,
        1 + n * (4 * d + nx + 2 * d + c0.n_state) + 3 * d,
        max_memory=max_memory,
        what="the framework run",
    )
    real = fw.exchange == "real"
    comm_on = real or (fw.comm is not None and not fw.comm.is_perfect(h))
    if exchange is not None:
        if real:
            raise ValidationError(
                describe("exchange", "'ideal' for agents in separate processes", fw.exchange)
            )
        comm_on = True  # the agents of other processes are heard through the network
    noise_on = fw.sensors is not None and not fw.sensors.is_exact
    limits_on = fw.actuators is not None and not fw.actuators.is_ideal
    if comm_on:
        if ideal_every != 1:
            raise ValidationError(
                describe(
                    "ideal_every",
                    "1 over an imperfect network (the network runs at the ideal step)",
                    ideal_every,
                )
            )
        model = fw.comm or CommModel()
        radius = fw.law.proximity_radius or 0.0
        comm_state = model.state(
            n, d, h, n_steps, fw.q0, fw.p0, radius, real=real, compact=_neighbourhood_law(fw.law)
        )
        check_recording(
            1,
            model.memory_bytes(n, d, h) // 8,
            max_memory=max_memory,
            what="the network's ring buffers",
        )
    else:
        comm_state = _nw.perfect_comm_state()
    imp = Imperfections(
        comm=comm_state,
        sensor=(fw.sensors or SensorModel()).state(),
        actuator=(fw.actuators or ActuatorModel()).state(n, d, h),
    )
    if parallel is not False:
        _passive_threads()  # before anything starts Numba's threads
    if parallel is None:
        import numba

        parallel = n >= PARALLEL_MIN_AGENTS and numba.get_num_threads() > 1
    t0 = _time.perf_counter()
    module, kind, kernels = _loop(
        fw,
        family,
        delay=taus is not None,
        comm=comm_on,
        noise=noise_on,
        limits=limits_on,
        parallel=parallel,
    )
    PP = np.zeros((n, max(a.params.size for a in fw.agents)))
    for i, a in enumerate(fw.agents):
        PP[i, : a.params.size] = a.params
    agents = AgentState(
        X=np.ascontiguousarray(fw.x0, dtype=float).copy(),
        PP=PP,
        kind=kind,
        CS=np.zeros((n, c0.n_state)),
        PC=_packs(controllers, h),
        KQ=np.full(n, float(fw.K_q)),
        Y=np.zeros((n, 2 * d)),
        U=np.zeros((n, d)),
        REF=np.zeros((n, 2 * d)),
        W=np.zeros((n, 5, nx)) if parallel else np.zeros((5, nx)),
        UD=np.zeros((n, d)),
        DIV=np.full(n, -1, dtype=np.int64),
        HOST=np.ones(n, np.int64),
    )
    if exchange is not None:
        modes = np.asarray(exchange.modes, np.int64)
        if modes.shape != (n,):
            raise ShapeError(describe("exchange.modes", f"{n} modes (one per agent)", modes.shape))
        comm_state.HOST[:] = modes
        agents.HOST[:] = modes == 1
    ideal = IdealState(
        Q=fw.q0.copy(),
        P=fw.p0.copy(),
        UC=np.zeros((n, d)),
        lead=np.zeros(3 * d),
        S=np.zeros((6, n, d)),
        MR=np.zeros((6, n, d)),
    )
    ideal.MR[0], ideal.MR[1] = ideal.Q, ideal.P
    rec = Recorder(
        T=np.full(n_rec, np.nan),
        Q=np.full((n_rec, n, d), np.nan),
        P=np.full((n_rec, n, d), np.nan),
        X=np.full((n_rec, n, nx), np.nan),
        U=np.full((n_rec, n, d), np.nan),
        REF=np.full((n_rec, n, 2 * d), np.nan),
        CS=np.full((n_rec, n, c0.n_state), np.nan),
        L=np.full((n_rec, 3 * d), np.nan),
    )
    info = np.zeros(3, dtype=np.int64)
    _trial_agents(fw.agents, agents.X, PP)
    if isinstance(fw.law, UserLaw):
        fw.law.trial(fw.q0, fw.p0, segments[0][2], fw.leader)
    if taus is None:
        line = DelayLine(np.zeros((1, 1, 1)), 0, 0.0)
    else:
        nd, fr = delay_steps(taus[0], h)
        line = DelayLine(np.zeros((nd + 2, n, d)), int(nd), float(fr))
    steps = Steps(
        n_total=n_steps,
        h=h,
        n_sample=n_sample,
        rec_every=record_every,
        bound=divergence_bound,
        ideal_method=methods[ideal_method],
        m_ideal=ideal_every,
        tracker=tracker_index,
    )

    def net_at(s: int, csr) -> Network:
        return network(
            fw.law, n, d, csr, _leader_at_py(fw.leader, s * h, d), s * h, _skin(fw.topology)
        )

    def warm() -> None:
        module.initialise(agents, ideal, steps.tracker)
        module.run_chunk(
            0, 0, steps, net_at(0, segments[0][2]), ideal, agents, rec, line, imp, info
        )

    with first_call(module):
        warm_up(warm, kernels, _signatures(kernels), what="the framework loop")
    compile_s = _time.perf_counter() - t0

    t1 = _time.perf_counter()
    code = 0
    for si, (s, e, csr) in enumerate(segments):
        net = net_at(s, csr)
        stop = e + 1 if si == len(segments) - 1 else e
        if exchange is None:
            pieces = chunks(stop - s, first=max(1, 20_000 // n))
        else:
            pieces = [(a - s, b - s) for a, b in _exchange_pieces(comm_state, s, stop)]
        for k0, k1 in pieces:
            if exchange is not None and exchange.at(s + k0, ideal, comm_state, net) is False:
                code = -1
                break
            try:
                code = module.run_chunk(
                    s + k0, s + k1, steps, net, ideal, agents, rec, line, imp, info
                )
            except Exception as exc:
                raise runtime_error(
                    kernels,
                    exc,
                    f"between t = {(s + k0) * h:.6g} and {min(s + k1, n_steps) * h:.6g} s",
                ) from exc
            if code != 0:
                break
            if progress is not None:
                progress(min(s + k1, n_steps), n_steps)
        if code != 0:
            break
    simulate_s = _time.perf_counter() - t1
    X = agents.X

    status, message = Status.SUCCESS, ""
    keep = n_rec
    if code == -1:  # the exchange ended the run: the steps not run stay NaN
        code = 0
    if code != 0:
        k_fail, agent, state = (int(v) for v in info)
        t_fail = k_fail * h
        if code == 1:
            status = Status.DIVERGED
            message = (
                f"simulation diverged at t = {t_fail:.6g} s (step {k_fail}): agent "
                f"{agent}, state x[{state}] = {float(X[agent, state]):.6g} exceeds the "
                f"bound {divergence_bound:g}"
            )
        else:
            status = Status.COLLISION
            message = f"ideal agents collided at t = {t_fail:.6g} s (step {k_fail}): agent {agent}"
        keep = (k_fail - 1) // record_every + 1 if code == 1 else k_fail // record_every + 1
        if throw:
            raise SimulationError(
                message, time=t_fail, agent=agent, index=state if code == 1 else None
            )
    r = {k: v[:keep] for k, v in rec._asdict().items()}
    signals = {
        "q_ideal": r["Q"],
        "p_ideal": r["P"],
        "x": r["X"],
        "q": r["X"][..., :d],
        "v": r["X"][..., d : 2 * d],
        "u": r["U"],
        "y_star": r["REF"][:, :, :d],
        "y_star_dot": r["REF"][:, :, d:],
        "q_leader": r["L"][:, :d],
        "p_leader": r["L"][:, d : 2 * d],
        "a_leader": r["L"][:, 2 * d :],
    }
    dims = {k: ("agent", "axis") for k in signals}
    dims["x"] = ("agent", "state")
    for k in ("q_leader", "p_leader", "a_leader"):
        dims[k] = ("axis",)
    for name, (a, b, dim_name) in c0.state_layout().items():
        signals[name] = r["CS"][:, :, a:b]
        dims[name] = ("agent", dim_name if dim_name not in ("output", "input") else "axis")
    attrs = {
        "h": h,
        "T_s": T_s,
        "K_q": fw.K_q,
        "tracker": getattr(fw.tracker, "name", ""),
        "ideal_method": ideal_method,
        "ideal_every": ideal_every,
        "record_every": record_every,
        **({} if taus is None else {"input_delay": taus[0]}),
        **({"network": _nw.network_stats(comm_state, n)} if comm_on else {}),
        "units": {k: u for k, (u, _) in _FRAMEWORK_UNITS.items()},
        "long_names": {k: ln for k, (_, ln) in _FRAMEWORK_UNITS.items()},
        "coords": {"axis": ["x", "y", "z"][:d], "agent": list(range(n))},
        "versions": versions(),
        "timing": {"compile_s": compile_s, "simulate_s": simulate_s, "parallel": parallel},
    }
    return FrameworkResult(
        time=r["T"], signals=signals, dims=dims, status=status, message=message, attrs=attrs
    )
