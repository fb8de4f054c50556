"""The compiled loop of the chapter-5 framework (see :mod:`l1coord.framework.core`).

The loop's module is built from declared parts (:func:`framework_kernels`):
``agent_step`` (one RK4 step of an agent, dispatching on its model kind, from
:func:`l1coord.sim.steppers.stepper_source`), ``ctrl_init``, ``ctrl_sample``,
``ctrl_control``, ``ctrl_advance`` (the tracker's kernels, one parameter and
state row per agent), ``ideal_accel``/``ideal_advance`` (the ideal network's steps
of :data:`l1coord.cooperative.ideal.STEP_SOURCE`, compiled in the ideal network's
own module for the cooperative law ``law_accel``, and shared by every loop of that
law), ``input_delay``, and the network,
sensor and actuator models of :mod:`l1coord.framework.network` (``comm_accel``,
``comm_advance``, ``sensor_noise``, ``actuator``: identity kernels for the perfect
network, exact sensors and ideal actuators; over an imperfect network
``comm_accel``, with the law inside it, is compiled in a module of its own per law,
:func:`exchange_module`, shared in the same way).  The arrays
travel in the named tuples of :mod:`l1coord.framework.workspace`.

Per step ``k`` (``t = k h``):

1. ideal accelerations ``u^c(t)`` from the ideal states only (the one place where
   information is exchanged: the graph is read or recomputed here; over an
   imperfect network, ``comm_accel`` broadcasts, delivers and evaluates each
   agent's law on what it received);
2. per agent: the measurement ``y = (v, q)`` (plus ``sensor_noise``); tracking
   reference ``y* = p^id + K_q (q^id - q)``, ``y*' = u^c + K_q (p^id - v)`` (``q``,
   ``v`` as measured); the tracker's sample (every ``T_s``) and
   control, held over the step;
3. record; 4. advance the trackers; 5. advance the ideal network (RK4 or
   Euler, as the ideal-only integrator; ``comm_advance`` with ``u^c`` held over
   an imperfect network); 6. advance every agent by RK4 with its held control
   (through ``input_delay`` and ``actuator``); 7. check every agent's state.

Input delay (``input_delay`` bound to
:func:`~l1coord.framework.workspace.ring_input_delay`): each agent receives the
control of the single-plant delay line (:mod:`l1coord.sim.templates`):
``(1 - a) u[k - n] + a u[k - n - 1]``, zero before ``t = 0``; ``a = 0`` copies, so
``tau = 0`` is the undelayed loop bit for bit.

Parallel loop (:func:`loop_source` with ``parallel=True``, compiled with
``parallel=True``): the per-agent work of steps 2, 4 and 6-7 (reference, tracker
sample and control; tracker advance; agent RK4 step and check) is spread over the
threads by agent (``prange``).  Each agent's arithmetic is the serial loop's, on
its own rows and its own stepper scratch ``W[i]``, and nothing is summed across
agents, so the results are the serial loop's bit for bit for any number of
threads; a diverging agent is reported as in the serial loop (the first agent,
its first state).  The recording is spread over the threads too; the measurement
(with its sensor-noise stream), the ideal network, the delay line and the actuators
stay serial.

Per-agent sections: the measurement, the tracking (reference, sample, control), the
trackers' advance and the agents' step are functions of their own
(``measure_agents``, ``track_agents``, ``advance_trackers``, ``step_agents``).  In the
single-thread loop they are compiled without reference counting (Numba's
``_nrt=False``): every array they index is the loop's, alive throughout, and each
agent's rows they take would otherwise cost two atomic operations.  That needs kernels
that allocate nothing and call nothing that returns an array, as the library's agents
and trackers (``loop_source(counted=True)`` is the loop for a user's kernel).

Multirate (``m_ideal > 1``): the ideal network steps by ``H = m_ideal h`` at every
``m_ideal``-th step (the same integrator, so its states at those times are the
ideal-only run's with step ``H``), evaluating its accelerations at both ends;
between them the trackers read ``q^id`` and ``p^id`` from cubic Hermite
interpolation (``O(H^4)``) and ``u^c`` from linear interpolation (``O(H^2)``).
"""

from __future__ import annotations

import dataclasses
import textwrap
from collections.abc import Mapping

from ..cooperative.ideal import network_module
from ..errors import ParameterTypeError, describe
from ..sim.codegen import Kernel, compile_loop
from ..sim.steppers import stepper_source
from . import network as _nw
from .workspace import no_input_delay, ring_input_delay

__all__ = [
    "NETWORK_LOOP",
    "PARALLEL_MIN_AGENTS",
    "exchange_module",
    "framework_kernels",
    "loop_source",
    "tracker_kernels",
]

PARALLEL_MIN_AGENTS = 5000
"""Agent count from which :func:`l1coord.framework.simulate_framework` runs the parallel
loop by default (with more than one Numba thread).

Each of the parallel sections costs tens of microseconds to hand out to threads that
wait passively, and the rest of a step (the ideal network with its neighbour search,
the delay line, the recording) stays serial, so the gain is bounded by the per-agent
share.  Measured on two cores with ``ch6-flocking-switching``'s agents under L1 at
``h = T_s = 1e-4``: the serial loop is faster at 1,000 agents (0.29-0.46 s against
0.55 s for 1,000 steps with ``ideal_every = 10``), the two are even at 3,000, and at
10,000 the parallel loop gains 1.1-1.2x (README, "Framework performance").  The
parallel loop is a second compiled module, so smaller groups keep the serial one.
"""

_IMPORTS = """
from l1coord.cooperative.ideal import _leader_at
"""

_LOOP = '''
@njit(cache=True#@parallel)
def run_chunk(k0, k1, steps, net, ideal, agents, rec, line, imp, info):
    """Advance the framework from step k0 to k1 (exclusive), recording every rec_every-th.

    With ``m_ideal > 1`` the ideal network takes one step ``H = m_ideal h`` every
    ``m_ideal`` steps (its state at the step's start and end in ``MR``) and the
    trackers read its state at ``t`` from cubic Hermite interpolation.

    Returns 0 (ran), 1 (an agent diverged: info = [step, agent, state]) or
    2 (ideal agents collided: info = [step, agent, -1]).
    """
    n_total = steps.n_total
    h = steps.h
    n_sample = steps.n_sample
    rec_every = steps.rec_every
    m_ideal = steps.m_ideal
    Q = ideal.Q
    P = ideal.P
    UC = ideal.UC
    lead = ideal.lead
    MR = ideal.MR
    X = agents.X
    Y = agents.Y
    U = agents.U
    REF = agents.REF
    PC = agents.PC
    CS = agents.CS
    KQ = agents.KQ
    kind = agents.kind
    PP = agents.PP
    UD = agents.UD
    HOST = agents.HOST
    S = ideal.S
    bound = steps.bound
    method = steps.ideal_method
    tk = steps.tracker
    leader0 = net.leader0
    t0_leader = net.t0
#@scratch
    n, d = Q.shape
    nx = X.shape[1]
    c_s = k0 % n_sample
    c_r = k0 % rec_every
    c_i = k0 % m_ideal
    big = m_ideal * h
    j = (k0 + rec_every - 1) // rec_every
    for k in range(k0, min(k1, n_total + 1)):
        t = k * h
#@measure
        if m_ideal == 1:
            # an imperfect network's agents read what they received (comm_accel); the
            # perfect network's comm_accel returns -2 and the law reads the ideal states
            st, net = comm_accel(k, t, net, imp.comm, Q, P, Y, lead, UC)
            if st == -2:
                st, net = ideal_accel(net, t, Q, P, lead, UC)
            if st >= 0:
                info[0] = k
                info[1] = st
                info[2] = -1
                return 2
        else:
            if c_i == 0:
                # one ideal step of H from t: MR = (q, p at t + H; q0, p0, u0 at t; u1 at t + H)
                st, net = ideal_accel(net, t, MR[0], MR[1], lead, MR[4])
                if st >= 0:
                    info[0] = k
                    info[1] = st
                    info[2] = -1
                    return 2
                for i in range(n):  # element by element: no broadcast code to compile
                    for a in range(d):
                        MR[2, i, a] = MR[0, i, a]
                        MR[3, i, a] = MR[1, i, a]
                if k < n_total:
                    st, net = ideal_advance(net, MR[0], MR[1], t, big, method,
                                            lead, MR[4], S)
                    if st < 0:
                        st, net = ideal_accel(net, t + big, MR[0], MR[1], lead, MR[5])
                    if st >= 0:  # within this ideal step [t, t + H]
                        info[0] = k
                        info[1] = st
                        info[2] = -1
                        return 2
            tau = c_i / m_ideal
            h00 = (2.0 * tau - 3.0) * tau * tau + 1.0
            h10 = ((tau - 2.0) * tau + 1.0) * tau
            h01 = (3.0 - 2.0 * tau) * tau * tau
            h11 = (tau - 1.0) * tau * tau
            for i in range(n):
                for a in range(d):
                    Q[i, a] = (h00 * MR[2, i, a] + h10 * big * MR[3, i, a]
                               + h01 * MR[0, i, a] + h11 * big * MR[1, i, a])
                    P[i, a] = (h00 * MR[3, i, a] + h10 * big * MR[4, i, a]
                               + h01 * MR[1, i, a] + h11 * big * MR[5, i, a])
                    UC[i, a] = (1.0 - tau) * MR[4, i, a] + tau * MR[5, i, a]
            _leader_at(leader0, t0_leader, t, lead)
            c_i += 1
            if c_i == m_ideal:
                c_i = 0
        sample = c_s == 0
#@track
        c_s += 1
        if c_s == n_sample:
            c_s = 0
        if c_r == 0:
            rec.T[j] = t
            for i in range(n):  # element by element: no broadcast code to compile
                for a in range(d):
                    rec.Q[j, i, a] = Q[i, a]
                    rec.P[j, i, a] = P[i, a]
                    rec.U[j, i, a] = U[i, a]
                for s in range(nx):
                    rec.X[j, i, s] = X[i, s]
                for s in range(2 * d):
                    rec.REF[j, i, s] = REF[i, s]
                for s in range(CS.shape[1]):
                    rec.CS[j, i, s] = CS[i, s]
            for s in range(lead.shape[0]):
                rec.L[j, s] = lead[s]
            j += 1
        c_r += 1
        if c_r == rec_every:
            c_r = 0
        if k == n_total:
            return 0
#@advance
        UA = actuator(k, input_delay(k, U, line, UD), imp.actuator)
        if m_ideal == 1:
            st, net = comm_advance(net, imp.comm, Q, P, t, h, method, UC)
            if st == -2:
                st, net = ideal_advance(net, Q, P, t, h, method, lead, UC, S)
            if st >= 0:
                info[0] = k + 1
                info[1] = st
                info[2] = -1
                return 2
#@step
    return 0


@njit(cache=True)
def initialise(agents, ideal, tk):
    Q = ideal.Q
    P = ideal.P
    X = agents.X
    n, d = Q.shape
    for i in range(n):
        for a in range(d):
            agents.Y[i, a] = X[i, d + a]
            agents.Y[i, d + a] = X[i, a]
            agents.REF[i, a] = P[i, a] + agents.KQ[i] * (Q[i, a] - X[i, a])
            agents.REF[i, d + a] = 0.0
        ctrl_init(tk, i, 0.0, agents.Y, agents.REF, agents.PC, agents.CS)

'''

#: The per-agent sections (module docstring): loops over the agents, at a function body's
#: indentation, reading the arrays under the names the loop gives them.
_MEASURE = """    for i in #@agents(n):  # the measurement y = (v, q)
        if HOST[i] != 1:
            continue
        for a in range(d):
            Y[i, a] = X[i, d + a]
            Y[i, d + a] = X[i, a]
        sensor_noise(k, i, Y[i], imp.sensor)
"""

_TRACK = """    for i in #@agents(n):
        if HOST[i] != 1:
            continue
        for a in range(d):
            ys = P[i, a] + KQ[i] * (Q[i, a] - Y[i, d + a])
            REF[i, a] = ys
            REF[i, d + a] = UC[i, a] + KQ[i] * (P[i, a] - Y[i, a])
        if sample:
            ctrl_sample(tk, i, t, Y, REF, PC, CS)
        ctrl_control(tk, i, t, Y, REF, PC, CS, U)
"""

_ADVANCE = """    for i in #@agents(n):
        if HOST[i] != 1:
            continue
        ctrl_advance(tk, i, t, Y, REF, U, PC, CS)
"""

_SERIAL_STEP = """    d1 = agents.W[0]
    d2 = agents.W[1]
    d3 = agents.W[2]
    d4 = agents.W[3]
    xt = agents.W[4]
    for i in range(n):
        if HOST[i] != 1:
            continue
        x = X[i]
        for s in range(nx):  # an agent with fewer states leaves its padding at rest
            d1[s] = 0.0
            d2[s] = 0.0
            d3[s] = 0.0
            d4[s] = 0.0
        agent_step(kind[i], t, x, UA[i], PP[i], h, d1, d2, d3, d4, xt)
        for s in range(nx):
            if not (abs(x[s]) <= bound):
                info[0] = k + 1
                info[1] = i
                info[2] = s
                return 1
"""

_PARALLEL_STEP = """    DIV = agents.DIV
    for i in prange(n):
        DIV[i] = -1
        if HOST[i] != 1:
            continue
        x = X[i]
        wi = agents.W[i]
        for s in range(nx):  # an agent with fewer states leaves its padding at rest
            wi[0, s] = 0.0
            wi[1, s] = 0.0
            wi[2, s] = 0.0
            wi[3, s] = 0.0
        agent_step(kind[i], t, x, UA[i], PP[i], h, wi[0], wi[1], wi[2], wi[3], wi[4])
        bad = -1
        for s in range(nx):
            if bad < 0 and not (abs(x[s]) <= bound):
                bad = s
        DIV[i] = bad
    for i in range(n):  # the first diverging agent, as the serial loop reports it
        if DIV[i] >= 0:
            info[0] = k + 1
            info[1] = i
            info[2] = DIV[i]
            return 1
"""

#: The single-thread loop's sections as functions of their own (the loop calls them).
_MEASURE_FUNCTION = """

@njit(cache=True#@counting)
def measure_agents(k, agents, imp):
    X = agents.X
    Y = agents.Y
    HOST = agents.HOST
    n = X.shape[0]
    d = Y.shape[1] // 2
#@measure
"""

_SECTION_FUNCTIONS = """


@njit(cache=True#@counting)
def track_agents(t, sample, ideal, agents, tk):
    Q = ideal.Q
    P = ideal.P
    UC = ideal.UC
    Y = agents.Y
    U = agents.U
    REF = agents.REF
    PC = agents.PC
    CS = agents.CS
    KQ = agents.KQ
    HOST = agents.HOST
    n, d = Q.shape
#@track


@njit(cache=True#@counting)
def advance_trackers(t, agents, tk):
    Y = agents.Y
    U = agents.U
    REF = agents.REF
    PC = agents.PC
    CS = agents.CS
    HOST = agents.HOST
    n = HOST.shape[0]
#@advance


@njit(cache=True#@counting)
def step_agents(k, t, h, agents, UA, bound, info):
    # 1 when an agent diverged (info: the step, the agent, its state), else 0
    X = agents.X
    HOST = agents.HOST
    kind = agents.kind
    PP = agents.PP
    n, nx = X.shape
#@step
    return 0
"""


def _fill(template: str, pieces: dict[str, str]) -> str:
    """``template`` with each declared piece's marker replaced by its text."""
    for marker, text in pieces.items():
        if marker not in template:
            raise RuntimeError(f"the framework loop's template lost its piece {marker.strip()}")
        template = template.replace(marker, text)
    return template


def _inline(section: str) -> str:
    # a section inside the loop over the steps
    return textwrap.indent(section, "    ")


_CALLS = {
    "#@scratch\n": "",
    "#@track\n": "        track_agents(t, sample, ideal, agents, tk)\n",
    "#@advance\n": "        advance_trackers(t, agents, tk)\n",
    "#@step\n": "        if step_agents(k, t, h, agents, UA, bound, info):\n            return 1\n",
}


def _with_sections(loop: dict, step: str, agents: str, options: str, functions: str) -> str:
    # the loop (its markers filled from ``loop`` and _CALLS), then the sections' functions
    sections = {"#@measure\n": _MEASURE} if "#@measure\n" in functions else {}
    sections |= {
        "#@track\n": _TRACK,
        "#@advance\n": _ADVANCE,
        "#@step\n": step,
        "#@agents": agents,
        "#@counting": options,
    }
    filled = _fill(_LOOP, {**_CALLS, **loop}).replace("#@agents", agents)  # (an inline one)
    return filled + _fill(functions, sections)


def _serial_loop(counted: bool) -> str:
    """The single-thread loop's source: the loop calls the per-agent sections, functions
    compiled without reference counting unless ``counted``."""
    loop = {"#@measure\n": "        measure_agents(k, agents, imp)\n", "#@parallel": ""}
    options = "" if counted else ", _nrt=False"
    return _with_sections(
        loop, _SERIAL_STEP, "range", options, _MEASURE_FUNCTION + _SECTION_FUNCTIONS
    )


#: The single-thread loop's source, its per-agent sections compiled without reference
#: counting (Numba's ``_nrt=False``: the arrays they index are the loop's, alive
#: throughout; each row of an array that a counting loop takes costs two atomic
#: operations).
NETWORK_LOOP = _serial_loop(counted=False)


#: The tracker kernels' arguments (docs/kernels.md); the dispatch takes the tracker index
#: ``tk``, the agent ``i`` and the arrays of all agents, and hands the kernel agent ``i``'s
#: rows (taken inside the branch, where Numba can drop their reference counting).
_TRACKER_ARGS = {
    "ctrl_init": ("t", "y", "ref", "pc", "cs"),
    "ctrl_sample": ("t", "y", "ref", "pc", "cs"),
    "ctrl_control": ("t", "y", "ref", "pc", "cs", "u"),
    "ctrl_advance": ("t", "y", "ref", "u", "pc", "cs"),
}


def tracker_kernels(family: list[dict]) -> dict[str, Kernel]:
    """The kernels of one or more trackers in one loop.

    ``family``: each tracker's ``controller.kernels()``.  Tracker ``j``'s kernels are
    bound as ``<alias>_t<j>`` (a kernel calling another of its tracker's kernels by
    name is bound to that tracker's, ``Kernel.bind``), and ``ctrl_init`` ..
    ``ctrl_advance`` take the tracker's index ``tk``, the agent ``i`` and the arrays of
    every agent, and call tracker ``tk``'s kernel on agent ``i``'s rows.
    A loop of one tracker has the one branch.
    """
    kernels: dict[str, Kernel] = {}
    for j, own in enumerate(family):
        missing = sorted(set(_TRACKER_ARGS) - set(own))
        if missing:
            raise ParameterTypeError(
                describe("controller.kernels()", f"the kernels {missing} too", sorted(own))
            )
        for alias, kern in own.items():
            bind = {}
            for u in kern.uses:  # the tracker's own kernels under its aliases
                target = (kern.bind or {}).get(u, u)
                bind[u] = f"{target}_t{j}" if target in own else target
            kernels[f"{alias}_t{j}"] = dataclasses.replace(kern, bind=bind or None)
    for alias, args in _TRACKER_ARGS.items():
        rows = ", ".join(a if a == "t" else f"{a}[i]" for a in args)
        lines = [f"def {alias}(tk, i, {', '.join(args)}):"]
        for j in range(len(family)):
            if len(family) > 1:
                lines.append(f"    {'if' if j == 0 else 'elif'} tk == {j}:")
            lines.append(f"    {'    ' if len(family) > 1 else ''}{alias}_t{j}({rows})")
        kernels[alias] = Kernel(
            source="\n".join(lines) + "\n",
            role="tracker dispatch",
            uses=tuple(f"{alias}_t{j}" for j in range(len(family))),
        )
    return kernels


def _dispatch_source(n_kinds: int) -> str:
    """Source of ``agent_step(kind, t, x, u, p, h, d1, d2, d3, d4, xt)``, calling the step
    ``agent_step0 .. {n-1}`` of the agent's kind."""
    lines = ["def agent_step(kind, t, x, u, p, h, d1, d2, d3, d4, xt):"]
    for i in range(n_kinds):
        if i == n_kinds - 1 and n_kinds > 1:
            lines.append("    else:")
        else:
            lines.append(f"    {'if' if i == 0 else 'elif'} kind == {i}:")
        lines.append(f"        agent_step{i}(t, x, u, p, h, d1, d2, d3, d4, xt)")
    return "\n".join(lines) + "\n"


def framework_kernels(
    derivatives: list[Kernel],
    controller_kernels: dict | list[dict],
    law_kernels: dict,
    n_states: int,
    delay: bool,
    comm: bool = False,
    noise: bool = False,
    limits: bool = False,
    network=None,
) -> dict[str, Kernel]:
    """The declared parts of one framework loop.

    ``derivatives``: one kernel ``f(t, x, u, p, dx)`` per agent kind, bound as
    ``agent_f0 ..``, each stepped by its RK4 step ``agent_step0 ..`` over the
    ``n_states`` padded states; the tracker's kernels (``controller_kernels``: one
    tracker's ``controller.kernels()``, or a list of several trackers', dispatched on
    the loop's tracker index, :func:`tracker_kernels`); the law's kernels
    (``law_accel`` among them); the ideal network's ``ideal_accel`` and
    ``ideal_advance``, bound as they are (``compiled=True`` of
    :class:`~l1coord.sim.codegen.Kernel`) from ``network``, its generated module for
    ``law_kernels`` (:func:`l1coord.cooperative.ideal.network_module`, built when not
    given);
    ``input_delay``; and the network's ``comm_accel`` (``comm``: the imperfect network,
    bound as it is from :func:`exchange_module`), ``comm_advance``, ``sensor_noise``
    (``noise``) and ``actuator`` (``limits``), identity kernels when off.
    """
    if network is None:
        network = network_module(law_kernels)
    kernels: dict[str, Kernel] = {}
    for i, kern in enumerate(derivatives):
        kernels[f"agent_f{i}"] = kern
        kernels[f"agent_step{i}"] = Kernel(
            source=stepper_source("rk4", f"agent_step{i}", f"agent_f{i}", n_states),
            role="agent RK4 step",
            uses=(f"agent_f{i}",),
        )
    kernels["agent_step"] = Kernel(
        source=_dispatch_source(len(derivatives)),
        role="agent dispatch",
        uses=tuple(f"agent_step{i}" for i in range(len(derivatives))),
    )
    if isinstance(controller_kernels, Mapping):
        controller_kernels = [controller_kernels]
    kernels.update(tracker_kernels(list(controller_kernels)))
    kernels.update(law_kernels)
    for alias in ("ideal_accel", "ideal_advance"):
        kernels[alias] = Kernel(func=getattr(network, alias), role="ideal network", compiled=True)
    kernels["input_delay"] = Kernel(
        func=ring_input_delay if delay else no_input_delay, role="input delay line"
    )
    if comm:
        # linked: the loop inlines the exchange (its machine code called instead made the
        # 50-agent network benchmark's loop 14 % slower)
        kernels["comm_accel"] = Kernel(
            func=exchange_module(law_kernels).comm_accel,
            role="network exchange",
            compiled=True,
            linked=True,
        )
        kernels["comm_advance"] = Kernel(func=_nw.comm_advance, role="sampled ideal step")
    else:
        kernels["comm_accel"] = Kernel(func=_nw.perfect_comm_accel, role="perfect network")
        kernels["comm_advance"] = Kernel(func=_nw.perfect_comm_advance, role="perfect network")
    kernels["sensor_noise"] = Kernel(
        func=_nw.gaussian_sensor_noise if noise else _nw.no_sensor_noise, role="sensor noise"
    )
    kernels["actuator"] = Kernel(
        func=_nw.limited_actuator if limits else _nw.no_actuator, role="actuator limits"
    )
    return kernels


_EXCHANGE_SOURCE = """
@njit(cache=True)
def comm_accel(k, t, net, comm, q, p, y, lead, out):
    return comm_exchange(k, t, net, comm, q, p, y, lead, out)
"""


def exchange_module(law_kernels: dict):
    """The imperfect network's exchange for the law's kernels (those the framework
    loop binds): the generated module whose ``comm_accel`` is
    :func:`l1coord.framework.network.comm_accel` with ``law_accel`` compiled into it.

    The framework's loops over an imperfect network bind it as it is (``compiled=True``
    of :class:`~l1coord.sim.codegen.Kernel`), so the loops of one law with different
    trackers, plants or sensors compile the exchange once per process and load it from
    Numba's cache in any other.
    """
    kernels = dict(law_kernels)
    kernels["comm_exchange"] = Kernel(
        func=_nw.comm_accel, role="network exchange", uses=("law_accel",)
    )
    return compile_loop(_EXCHANGE_SOURCE, kernels, name="exchange")


def _parallel_loop(counted: bool) -> str:
    """The parallel loop's source: the measurement inside it, the other per-agent
    sections functions of their own, every one compiled with ``parallel=True`` and
    ``prange`` over the agents (the agent step with divergence flags); the sections
    without reference counting unless ``counted``."""
    loop = {"#@measure\n": _inline(_MEASURE), "#@parallel": ", parallel=True"}
    options = ", parallel=True" + ("" if counted else ", _nrt=False")
    return _with_sections(loop, _PARALLEL_STEP, "prange", options, _SECTION_FUNCTIONS)


def loop_source(parallel: bool = False, counted: bool = False) -> str:
    """The framework loop's template (the ideal network's steps are kernels of its own
    module, :func:`framework_kernels`).

    ``parallel``: the loop whose per-agent sections run on all threads (module
    docstring); it needs ``AgentState.W`` of shape ``(N, 5, nx)``.  ``counted``: the
    single-thread loop's per-agent sections count references to the arrays they pass
    around, as compiled code does by default; without (``NETWORK_LOOP``) they may
    inline only kernels that allocate nothing and call nothing that returns an array,
    as the library's agents and trackers, so :func:`l1coord.framework.simulate_framework`
    binds the counted sections for a user's kernel.
    """
    return _IMPORTS + (_parallel_loop(counted) if parallel else _serial_loop(counted))
