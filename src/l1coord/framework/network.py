"""Imperfect networks and sensors in the framework loop.

A :class:`CommModel` describes what travels on every directed link ``j -> i``
(agent ``i`` listens to agent ``j``); :class:`SensorModel` and
:class:`ActuatorModel` describe the real agents' measurement noise and actuator
limits.  They are data on the :class:`~l1coord.framework.Framework`; the loop of
:mod:`l1coord.framework.template` binds their kernels under the aliases
``comm_accel``, ``comm_advance``, ``sensor_noise`` and ``actuator``.  For the
perfect network, exact sensors and ideal actuators these are identity kernels
(:func:`perfect_comm_accel`, :func:`perfect_comm_advance`, :func:`no_sensor_noise`,
:func:`no_actuator`), so the loop is the perfect one bit for bit and compiles none
of the network's code.

Over an imperfect network the ideal network is a sampled-data system at the ideal
step ``h`` (the exact semantics are in ``docs/networks.md``).  At step ``k``
(``t = k h``):

1. every agent ``j`` whose clock ticks (``k = off_j (mod n_c)``, ``T_c = n_c h``)
   broadcasts ``(k, q_j, p_j)``; on each outgoing link the message is lost
   (Bernoulli, or Gilbert-Elliott with a per-link channel state), or given the delay
   ``tau`` plus seeded jitter, and arrives at the first step ``>= t + delay``; a delay
   beyond ``max_delay`` discards it (expired);
2. every link takes the messages that arrive at ``k``; one that is fresher (by its
   stamp) than the held message replaces it, an older one is discarded (stale);
3. every agent ``i`` evaluates the law on its own view: its own state (or, with
   ``delay_form="self"``, its own state ``tau`` earlier) and, for each neighbour,
   the held message (zero-order hold, or extrapolated by the received velocity);
   a neighbour not yet heard from is absent; for a proximity law the neighbours
   are the agents whose *received* position lies within the law's radius;
4. each ideal agent holds its ``u^c_i`` over ``[t, t + h)`` (exact integration of
   the double integrator; ``ideal_method="euler"``: semi-implicit Euler).

Random numbers come from a counter-based hash of ``(seed, stream, receiver,
sender, step)``: a draw does not depend on the chunking of the run or on any
other draw, so runs are reproducible and a link's losses do not change when
another setting changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from .._validate import finite_float
from ..cooperative.ideal import EULER, _leader_at
from ..errors import ShapeError, ValidationError, describe

__all__ = [
    "CommModel",
    "SensorModel",
    "ActuatorModel",
    "CommState",
    "SensorState",
    "ActuatorState",
    "Imperfections",
    "perfect_comm_accel",
    "perfect_comm_advance",
    "comm_accel",
    "comm_advance",
    "no_sensor_noise",
    "gaussian_sensor_noise",
    "no_actuator",
    "limited_actuator",
    "uniform01",
    "network_stats",
]

_JITTER = {"none": 0, "uniform": 1, "exponential": 2}
_LOSS = {"bernoulli": 1, "gilbert_elliott": 2}
_HOLD = {"zoh": 0, "extrapolate": 1}
_FORM = {"neighbours": 0, "self": 1}
_EXCHANGE = ("ideal", "real")

# streams of the counter-based generator
_S_LOSS, _S_GE, _S_DELAY, _S_NOISE = 1, 2, 3, 4


def _probability(name: str, value) -> float:
    v = finite_float(name, value)
    if not 0.0 <= v <= 1.0:
        raise ValidationError(describe(name, "a probability in [0, 1]", value))
    return v


def _nonneg(name: str, value) -> float:
    v = finite_float(name, value)
    if v < 0.0:
        raise ValidationError(describe(name, "a value >= 0", value))
    return v


def _choice(name: str, value, options) -> str:
    if value not in options:
        raise ValidationError(describe(name, " or ".join(repr(o) for o in options), value))
    return value


def _seed(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValidationError(describe(name, "an integer >= 0", value))
    return int(value)


def _steps_of(name: str, value: float, h: float) -> int:
    """``value / h`` as an integer, refusing a value that is not a multiple of ``h``."""
    n = round(value / h)
    if abs(n * h - value) > 1e-9 * max(h, abs(value)):
        raise ValidationError(describe(name, f"a multiple of the ideal step {h:g} s", value))
    return int(n)


@dataclass(frozen=True)
class CommModel:
    """The communication model of every directed link ``j -> i``.

    Parameters
    ----------
    T_c : float, optional
        Broadcast period [s], a multiple of the ideal step; ``None`` (default): every
        ideal step.
    clock_offsets : array_like or "random", optional
        Per-agent phase of the broadcast clock [s], each in ``[0, T_c)`` and a
        multiple of the ideal step (agent ``j`` broadcasts at ``t = off_j + m T_c``);
        ``"random"`` draws them uniformly from ``seed``; ``None``: all zero.
    tau : float
        Constant delay [s], ``>= 0``.
    jitter : {"none", "uniform", "exponential"}
        Random delay added to ``tau``: ``uniform(0, jitter_scale)`` or exponential of
        mean ``jitter_scale``.
    jitter_scale : float
        Width (uniform) or mean (exponential) of the jitter [s].
    max_delay : float, optional
        A message delayed beyond this is discarded (expired; the lifespan of a
        middleware sample).  Default: ``tau + jitter_scale`` (uniform, no expiry),
        ``tau + 10 jitter_scale`` (exponential), ``tau`` otherwise.
    loss : {"bernoulli", "gilbert_elliott"}
        Loss process of each link.
    p_loss : float
        Bernoulli loss probability per message.
    p_gb, p_bg : float
        Gilbert-Elliott transition probabilities good -> bad and bad -> good, drawn per
        message before its loss.
    p_loss_good, p_loss_bad : float
        Gilbert-Elliott loss probabilities in the good and the bad state.
    hold : {"zoh", "extrapolate"}
        What the receiver uses between messages: the last message, or its position
        extrapolated by its velocity, ``q_j + (t - t_stamp) p_j``.
    delay_form : {"neighbours", "self"}
        ``"neighbours"``: only neighbours' states are delayed; ``"self"``: the agent's
        own state enters its law delayed by ``tau`` as well (Olfati-Saber and Murray
        2004).
    seed : int
        Seed of the loss, jitter and random clock offsets.
    """

    T_c: float | None = None
    clock_offsets: object = None
    tau: float = 0.0
    jitter: str = "none"
    jitter_scale: float = 0.0
    max_delay: float | None = None
    loss: str = "bernoulli"
    p_loss: float = 0.0
    p_gb: float = 0.0
    p_bg: float = 1.0
    p_loss_good: float = 0.0
    p_loss_bad: float = 1.0
    hold: str = "zoh"
    delay_form: str = "neighbours"
    seed: int = 0

    def __post_init__(self):
        if self.T_c is not None:
            t_c = finite_float("T_c", self.T_c)
            if t_c <= 0.0:
                raise ValidationError(describe("T_c", "a period > 0", self.T_c))
            object.__setattr__(self, "T_c", t_c)
        object.__setattr__(self, "tau", _nonneg("tau", self.tau))
        _choice("jitter", self.jitter, _JITTER)
        object.__setattr__(self, "jitter_scale", _nonneg("jitter_scale", self.jitter_scale))
        _choice("loss", self.loss, _LOSS)
        for name in ("p_loss", "p_gb", "p_bg", "p_loss_good", "p_loss_bad"):
            object.__setattr__(self, name, _probability(name, getattr(self, name)))
        _choice("hold", self.hold, _HOLD)
        _choice("delay_form", self.delay_form, _FORM)
        object.__setattr__(self, "seed", _seed("seed", self.seed))
        if self.max_delay is not None:
            md = _nonneg("max_delay", self.max_delay)
            if md < self.tau:
                raise ValidationError(
                    describe("max_delay", f"a delay >= tau = {self.tau:g} s", self.max_delay)
                )
            object.__setattr__(self, "max_delay", md)
        off = self.clock_offsets
        if off is not None and not (isinstance(off, str) and off == "random"):
            arr = np.asarray(off, dtype=float)
            if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValidationError(
                    describe("clock_offsets", "'random' or offsets >= 0 [s], one per agent", off)
                )
            object.__setattr__(self, "clock_offsets", tuple(float(v) for v in arr))
        elif isinstance(off, str) and off != "random":
            raise ValidationError(describe("clock_offsets", "'random' or offsets [s]", off))

    @property
    def delay_bound(self) -> float:
        """The largest delay a message may have [s] (a longer one is discarded)."""
        if self.max_delay is not None:
            return self.max_delay
        if self.jitter == "uniform":
            return self.tau + self.jitter_scale
        if self.jitter == "exponential":
            return self.tau + 10.0 * self.jitter_scale
        return self.tau

    @property
    def lossless(self) -> bool:
        """Whether no message can be lost."""
        if self.loss == "bernoulli":
            return self.p_loss == 0.0
        return self.p_loss_good == 0.0 and (self.p_loss_bad == 0.0 or self.p_gb == 0.0)

    def is_perfect(self, h: float) -> bool:
        """Whether the model is the perfect network at ideal step ``h``: every state is
        received at once (the loop then binds the perfect network's kernels)."""
        every_step = self.T_c is None or abs(self.T_c - h) <= 1e-12 * h
        no_offsets = self.clock_offsets is None or (
            not isinstance(self.clock_offsets, str) and not any(self.clock_offsets)
        )
        no_jitter = self.jitter == "none" or self.jitter_scale == 0.0
        return every_step and no_offsets and no_jitter and self.tau == 0.0 and self.lossless

    def state(
        self,
        n: int,
        dim: int,
        h: float,
        n_steps: int,
        q0,
        p0,
        radius: float,
        real: bool = False,
        compact: bool = False,
    ):
        """The compiled loop's :class:`CommState` for ``n`` agents at ideal step ``h``;
        ``real``: the agents exchange their measured real states; ``compact``: the
        law is evaluated on each agent's neighbourhood alone (for a law whose row ``i``
        reads only rows ``i`` and its neighbours' and no per-agent parameter).

        Refuses a broadcast period or clock offsets that are not multiples of ``h``,
        and a delay bound beyond the horizon of ``n_steps`` steps.
        """
        n_c = 1 if self.T_c is None else _steps_of("T_c", self.T_c, h)
        if n_c < 1:
            raise ValidationError(describe("T_c", f"a period >= the ideal step {h:g} s", self.T_c))
        if self.clock_offsets is None:
            off = np.zeros(n, np.int64)
        elif isinstance(self.clock_offsets, str):
            off = np.array(
                [int(uniform01(self.seed, 5, 0, j, 0) * n_c) for j in range(n)], np.int64
            )
        else:
            if len(self.clock_offsets) != n:
                raise ShapeError(
                    describe("clock_offsets", f"{n} offsets (one per agent)", self.clock_offsets)
                )
            off = np.array([_steps_of("clock_offsets", v, h) for v in self.clock_offsets], np.int64)
            if np.any(off >= n_c):
                raise ValidationError(
                    describe("clock_offsets", f"offsets in [0, T_c = {n_c * h:g} s)", off * h)
                )
        bound = self.delay_bound
        if bound > n_steps * h + 1e-12:
            raise ValidationError(
                describe("tau", f"a delay bound within the horizon {n_steps * h:g} s", bound)
            )
        max_ds = int(math.ceil(bound / h - 1e-9))
        n_self = _steps_of("tau", self.tau, h) if self.delay_form == "self" else 0
        nb = max_ds + 2
        links = n * n
        scale = self.jitter_scale if self.jitter != "none" else 0.0
        x0 = np.zeros((n, 2 * dim))
        x0[:, :dim] = q0
        x0[:, dim:] = p0
        # compact: every agent's view side by side (its own row, then its neighbours')
        rows = n * n if compact else n
        entries = n * (n - 1) if compact else n
        return CommState(
            n_c=n_c,
            h=float(h),
            off=off,
            tau=self.tau,
            jitter=_JITTER[self.jitter] if scale > 0.0 else 0,
            scale=scale,
            max_delay=bound,
            loss=_LOSS[self.loss],
            p_loss=self.p_loss,
            p_gb=self.p_gb,
            p_bg=self.p_bg,
            p_good=self.p_loss_good,
            p_bad=self.p_loss_bad,
            hold=_HOLD[self.hold],
            n_self=n_self,
            seed=self.seed,
            radius=float(radius),
            compact=int(compact),
            real=int(real),
            RQ=np.zeros((n, dim)),
            RP=np.zeros((n, dim)),
            X0=x0,
            LB=link_bases(self.seed, n),
            HIST=np.zeros((nb, 2 * dim, n)),
            ARR=np.full((nb, links), -1, np.int64),
            HS=np.full(links, -1, np.int64),
            HX=np.zeros((2 * dim, links)),
            GE=np.zeros(links, np.int64),
            SENT=np.zeros(links, np.int64),
            LOST=np.zeros(links, np.int64),
            EXPIRED=np.zeros(links, np.int64),
            STALE=np.zeros(links, np.int64),
            AGE_SUM=np.zeros(links),
            AGE_N=np.zeros(links, np.int64),
            AGE_MAX=np.zeros(links),
            VQ=np.zeros((rows, dim)) if compact else np.array(q0, dtype=float),
            VP=np.zeros((rows, dim)) if compact else np.array(p0, dtype=float),
            OUT=np.zeros((rows, dim)),
            CP=np.zeros(rows + 1, np.int64),
            CI=np.zeros(max(entries, 1), np.int64),
            CJ=np.zeros(max(entries, 1), np.int64),
            CW=np.zeros(max(entries, 1)),
            VROW=np.zeros(n, np.int64),
            HOST=np.ones(n, np.int64),
            TICK=np.zeros(n, np.bool_),
            FLAG=np.zeros(n, np.bool_),
            SCRATCH=np.zeros((2, n)),
        )

    def memory_bytes(self, n: int, dim: int, h: float) -> int:
        """Bytes of the ring buffers for ``n`` agents at ideal step ``h``."""
        nb = int(math.ceil(self.delay_bound / h - 1e-9)) + 2
        return 8 * nb * (n * n + n * 2 * dim)


class CommState(NamedTuple):
    """The compiled network's settings, ring buffers and counters.

    Links are indexed ``L = i n + j`` (receiver ``i``, sender ``j``).  The arrays are
    laid out component by component, so that a receiver's links are contiguous in each
    (the exchange handles them a whole receiver at a time).  ``LB`` (3, N^2): the
    counters' fixed-part hashes of every link (``link_bases``); ``HIST``
    (n_buf, 2 dim, N): every agent's broadcast state ``(q, p)`` by step; ``ARR``
    (n_buf, N^2): the freshest send step arriving at each step slot (-1: none); ``HS``
    (N^2,), ``HX`` (2 dim, N^2): the held message's send step (-1: none yet) and
    state; ``GE``: the Gilbert-Elliott
    state (0 good, 1 bad); per-link counters of sent, lost, expired and stale
    messages; the age of information's sum, sample count and maximum.  ``HOST`` (N,)
    says who steps each agent: 1 this loop (every agent, in one process); with the
    agents spread over processes (:mod:`l1coord.distributed`) 0 for an agent of another
    process whose broadcasts the exchange writes into ``HIST`` (the loop schedules
    their delivery by this model), 2 for one whose received messages the exchange
    writes into ``HS``, ``HX`` itself, 3 for one dropped from every neighbour set.
    The loop sends, receives and evaluates the law for the agents with ``HOST = 1``
    only.  ``TICK`` (N,) is scratch: the agents this loop sends for at the current step
    (their clock ticks and ``HOST < 2``); so are ``FLAG`` (N,) and ``SCRATCH`` (2, N),
    a receiver's per-link flags and values.
    ``VQ``, ``VP``, ``OUT``, ``CP``, ``CI``, ``CJ``, ``CW`` hold the agents' views and
    their graph; for a law evaluated on each neighbourhood alone (``compact``) the views
    lie side by side, agent ``i``'s own row at ``VROW[i]`` followed by its neighbours'.
    """

    n_c: int
    h: float
    off: np.ndarray
    tau: float
    jitter: int
    scale: float
    max_delay: float
    loss: int
    p_loss: float
    p_gb: float
    p_bg: float
    p_good: float
    p_bad: float
    hold: int
    n_self: int
    seed: int
    radius: float
    compact: int
    real: int
    RQ: np.ndarray
    RP: np.ndarray
    X0: np.ndarray
    LB: np.ndarray
    HIST: np.ndarray
    ARR: np.ndarray
    HS: np.ndarray
    HX: np.ndarray
    GE: np.ndarray
    SENT: np.ndarray
    LOST: np.ndarray
    EXPIRED: np.ndarray
    STALE: np.ndarray
    AGE_SUM: np.ndarray
    AGE_N: np.ndarray
    AGE_MAX: np.ndarray
    VQ: np.ndarray
    VP: np.ndarray
    OUT: np.ndarray
    CP: np.ndarray
    CI: np.ndarray
    CJ: np.ndarray
    CW: np.ndarray
    VROW: np.ndarray
    HOST: np.ndarray
    TICK: np.ndarray
    FLAG: np.ndarray
    SCRATCH: np.ndarray


def perfect_comm_state() -> int:
    """The state the perfect network's kernels receive and never read: ``0``.

    A loop's compiled code takes every field of the state it is given, so a number
    rather than a :class:`CommState` of placeholder arrays keeps the perfect
    network's loop smaller to compile.
    """
    return 0


# ----------------------------------------------------------------- random numbers


@register_jitable
def _mul32(x, c):
    # (x * c) mod 2^32 (x, c < 2^32): the compiled int64 product wraps mod 2^64 and
    # Python's is exact, so the low 32 bits agree
    return (x * c) & 0xFFFFFFFF


@register_jitable
def _mix32(x):
    # a 32-bit integer finaliser (the "lowbias32" hash of C. Wellons)
    x = x & 0xFFFFFFFF
    x ^= x >> 16
    x = _mul32(x, 0x7FEB352D)
    x ^= x >> 15
    x = _mul32(x, 0x846CA68B)
    x ^= x >> 16
    return x


@register_jitable
def _base(seed, stream, a, b):
    # the hash of a counter's fixed part (seed, stream, a, b)
    x = _mix32((seed & 0xFFFFFFFF) + 0x9E3779B9)
    x = _mix32(x + (seed >> 32) + 0x7F4A7C15)
    x = _mix32(x + stream + 0x632BE5AB)
    x = _mix32(x + a + 0x85EBCA6B)
    return _mix32(x + b + 0xC2B2AE35)


@register_jitable
def _bits(base, k):
    # the 32 random bits of step k from a counter's fixed-part hash
    x = _mix32(base + (k & 0xFFFFFFFF) + 0x27D4EB2F)
    return _mix32(x + (k >> 32) + 0x165667B1)


@register_jitable
def _draw(base, k):
    # the uniform draw of step k from a counter's fixed-part hash
    return (_bits(base, k) + 0.5) / 4294967296.0


@register_jitable
def _below(p):
    # the number of bit patterns whose draw is below p: _draw(b, k) < p exactly when
    # _bits(b, k) < _below(p) (the draw is (x + 0.5) / 2^32, every step of it exact)
    return int(math.ceil(p * 4294967296.0 - 0.5))


@register_jitable
def uniform01(seed, stream, a, b, k):
    """A uniform draw in ``(0, 1)`` from the counter ``(seed, stream, a, b, k)``.

    The same counter always gives the same number, compiled or in plain Python.
    """
    return _draw(_base(seed, stream, a, b), k)


def link_bases(seed: int, n: int) -> np.ndarray:
    """The counters' fixed-part hashes of every link ``L = i n + j`` and stream
    (loss, Gilbert-Elliott state, delay): a ``(3, N^2)`` int64 array, one row per
    stream."""
    agents = np.arange(n, dtype=np.int64)
    i, j = np.repeat(agents, n), np.tile(agents, n)
    out = np.empty((3, n * n), np.int64)
    for c, stream in enumerate((_S_LOSS, _S_GE, _S_DELAY)):
        # the hash on arrays: int64 products wrap as the compiled ones do, so every
        # entry is the scalar _base(seed, stream, i, j)
        out[c] = _base(seed, stream, i, j)
    return out


# ----------------------------------------------------------------- perfect network


def perfect_comm_accel(k, t, net, comm, q, p, y, lead, out):
    """The perfect network: nothing to do here (``-2``); the loop evaluates the ideal
    network's law on its own states."""
    return -2, net


def perfect_comm_advance(net, comm, q, p, t, h, method, uc):
    """The perfect network: nothing to do here (``-2``); the loop advances the ideal
    network with its own integrator."""
    return -2, net


# ----------------------------------------------------------------- imperfect network


@register_jitable
def _broadcast(k, comm, q, p):
    # every hosted agent's state of step k into the history ring, and whose clock ticks
    n, dim = q.shape
    slot = k % comm.HIST.shape[0]
    for j in range(n):
        if comm.HOST[j] == 1:
            for a in range(dim):
                comm.HIST[slot, a, j] = q[j, a]
                comm.HIST[slot, dim + a, j] = p[j, a]
        ticks = comm.n_c == 1 or (k >= comm.off[j] and (k - comm.off[j]) % comm.n_c == 0)
        comm.TICK[j] = ticks and comm.HOST[j] < 2  # (this loop sends for HOST 0 and 1)


@register_jitable
def _delay_steps(delay, h):
    # the number of whole steps from a send to its arrival: the first step at or after
    # the send's time plus delay
    return max(0, int(math.ceil(delay / h - 1e-9)))


@register_jitable
def _slot_after(k, delay, h, nb):
    # the ring slot of the first step at or after k h + delay
    return (k + _delay_steps(delay, h)) % nb


@register_jitable(inline="always")
def _own_row(i, me, q, p, ks, n_self, X0, HIST, VQ, VP):
    # agent i's own row of its view at row me: its state now, or (delay_form "self") the
    # one it broadcast n_self steps ago, ks = k - n_self (its initial state before)
    dim = q.shape[1]
    nb = HIST.shape[0]
    for a in range(dim):
        if n_self == 0:
            VQ[me, a] = q[i, a]
            VP[me, a] = p[i, a]
        elif ks < 0:
            VQ[me, a] = X0[i, a]
            VP[me, a] = X0[i, dim + a]
        else:
            VQ[me, a] = HIST[ks % nb, a, i]
            VP[me, a] = HIST[ks % nb, dim + a, i]


@register_jitable(inline="always")
def _close_view(CP, VROW, i, me, eb, cnt):
    # agent i's view alone (compact): row me the agent, the next cnt rows its neighbours,
    # its graph entries from eb; returns the next view's first row and first entry
    CP[me] = eb
    for r in range(me + 1, me + cnt + 2):
        CP[r] = eb + cnt
    VROW[i] = me
    return me + cnt + 1, eb + cnt


@register_jitable
def _proximity_views(k, t, comm, q, p):
    """Every hosted agent's view side by side (``compact``) under a proximity law with
    Bernoulli loss and one delay, where every agent may hear every other; returns the
    number of rows.

    The links into each receiver ``i`` are handled all at once: each stage is a loop
    over the senders ``j`` of arithmetic and selections alone (which the compiler
    vectorises), the same operations on every link as the per-link pass of
    :func:`comm_accel`.  One call per step: every array is taken out of ``comm`` once
    (a call, or an array view, inside the loops would change reference counts).
    """
    n, dim = q.shape
    h = comm.h
    HIST, ARR, HS, HX, TICK = comm.HIST, comm.ARR, comm.HS, comm.HX, comm.TICK
    SENT, LOST, EXPIRED, STALE = comm.SENT, comm.LOST, comm.EXPIRED, comm.STALE
    AGE_SUM, AGE_N, AGE_MAX = comm.AGE_SUM, comm.AGE_N, comm.AGE_MAX
    VQ, VP, CP, CI, CJ, CW = comm.VQ, comm.VP, comm.CP, comm.CI, comm.CJ, comm.CW
    LB, HOST, VROW, FLAG, SCRATCH = comm.LB, comm.HOST, comm.VROW, comm.FLAG, comm.SCRATCH
    nb = HIST.shape[0]
    slot = k % nb
    threshold = _below(comm.p_loss)  # lost: the draw's bits below it
    # every message of step k is due at one slot, or expires; the messages due now are
    # those of step kd
    ds = _delay_steps(comm.tau, h)
    s_fixed = (k + ds) % nb if comm.tau <= comm.max_delay else -1
    kd = k - ds if s_fixed >= 0 else -1
    extrapolate = comm.hold == 1
    r2 = comm.radius * comm.radius
    ks = k - comm.n_self
    r_next = 0  # the first row of the next agent's view
    e_next = 0  # its first graph entry
    for i in range(n):
        if HOST[i] != 1:
            continue
        me = r_next
        eb = e_next
        _own_row(i, me, q, p, ks, comm.n_self, comm.X0, HIST, VQ, VP)
        base = i * n
        # send: the message of step k on each link is lost, or due at slot s_fixed
        if threshold > 0:
            for j in range(n):
                FLAG[j] = _bits(LB[0, base + j], k) < threshold
        else:  # (no loss: no draws)
            for j in range(n):
                FLAG[j] = False
        for j in range(n):
            lk = base + j
            tick = TICK[j] & (j != i)
            sent = tick & ~FLAG[j]
            SENT[lk] += tick
            LOST[lk] += tick & FLAG[j]
            if s_fixed >= 0:
                ARR[s_fixed, lk] = k if sent else ARR[s_fixed, lk]
            else:
                EXPIRED[lk] += sent
        # receive: the freshest message due now replaces an older held one
        late = False
        for j in range(n):
            lk = base + j
            a = ARR[slot, lk]
            ARR[slot, lk] = -1
            arrived = (a >= 0) & (k - a >= 0) & (k - a < nb)  # (older: a switch's leftover)
            fresh = arrived & (a > HS[lk])
            STALE[lk] += arrived & ~fresh
            HS[lk] = a if fresh else HS[lk]
            FLAG[j] = fresh
            late |= fresh & (a != kd)
        if late:  # (under one delay every message due now is of step kd)
            for j in range(n):
                if FLAG[j]:
                    ia = HS[base + j] % nb
                    for c in range(2 * dim):
                        HX[c, base + j] = HIST[ia, c, j]
        elif kd >= 0:
            src = kd % nb
            for c in range(2 * dim):
                for j in range(n):
                    if FLAG[j]:
                        HX[c, base + j] = HIST[src, c, j]
        # the held message's age, and the view's squared distance (NaN: not heard from)
        for j in range(n):
            lk = base + j
            hs = HS[lk]
            heard = hs >= 0
            age = t - hs * h
            AGE_SUM[lk] += age if heard else 0.0
            AGE_N[lk] += heard
            AGE_MAX[lk] = age if heard & (age > AGE_MAX[lk]) else AGE_MAX[lk]
            SCRATCH[0, j] = age if extrapolate else 0.0
            SCRATCH[1, j] = 0.0 if heard else np.nan
        for a in range(dim):
            mine = VQ[me, a]
            for j in range(n):
                dq = HX[a, base + j] + SCRATCH[0, j] * HX[dim + a, base + j] - mine
                SCRATCH[1, j] += dq * dq
        # view: the neighbours within the radius, in the order of the senders
        cnt = 0
        for j in range(n):
            if not SCRATCH[1, j] < r2:
                continue
            lk = base + j
            row = me + cnt + 1
            for a in range(dim):
                VQ[row, a] = HX[a, lk] + SCRATCH[0, j] * HX[dim + a, lk]
                VP[row, a] = HX[dim + a, lk]
            CI[eb + cnt] = row
            CJ[eb + cnt] = j
            CW[eb + cnt] = 1.0
            cnt += 1
        r_next, e_next = _close_view(CP, VROW, i, me, eb, cnt)
    return r_next


def comm_accel(k, t, net, comm, q, p, y, lead, out):
    """Broadcast, deliver, and evaluate each agent's law on what it has received.

    The agents exchange their ideal states ``q``, ``p``, or (``comm.real``) their
    measured real states from ``y = (v, q)`` (N, 2 dim).  Writes ``u^c`` into ``out``
    and returns ``(status, net)`` as the ideal network's ``ideal_accel`` (the law's
    status, or -1).  The law (``law_accel``) is evaluated on each agent ``i``'s view
    with a graph whose only non-empty row is ``i``'s: once per agent, or (``compact``)
    once for all the agents' views side by side, a block-diagonal graph whose blocks
    give each row exactly what its view alone gives.

    Each of agent ``i``'s incoming links is handled in one pass: the message sent on it
    at ``k`` (loss, delay, its arrival slot), the messages arriving at ``k`` (the freshest
    one held), the age of the held one, and the neighbour's row of ``i``'s view.  The
    links are independent of one another, so this is the order "all send, all receive,
    then each view" of the module docstring.  Under a proximity law with Bernoulli loss
    and one delay, where every agent may hear every other, ``_proximity_views`` does
    the same for all of ``i``'s links at once, stage by stage.
    """
    n, dim = q.shape
    h = comm.h
    if comm.real == 1:
        for i in range(n):
            for a in range(dim):
                comm.RQ[i, a] = y[i, dim + a]
                comm.RP[i, a] = y[i, a]
        q = comm.RQ
        p = comm.RP
    _broadcast(k, comm, q, p)
    _leader_at(net.leader0, net.t0, t, lead)
    HIST, ARR, HS, HX = comm.HIST, comm.ARR, comm.HS, comm.HX
    SENT, LOST, EXPIRED, STALE = comm.SENT, comm.LOST, comm.EXPIRED, comm.STALE
    AGE_SUM, AGE_N, AGE_MAX = comm.AGE_SUM, comm.AGE_N, comm.AGE_MAX
    LB, GE, HOST, TICK = comm.LB, comm.GE, comm.HOST, comm.TICK
    VQ, VP, OUT, CP, CI, CJ, CW = comm.VQ, comm.VP, comm.OUT, comm.CP, comm.CI, comm.CJ, comm.CW
    loss, p_loss, jitter, hold = comm.loss, comm.p_loss, comm.jitter, comm.hold
    compact = comm.compact == 1
    nb = HIST.shape[0]
    slot = k % nb
    prox = comm.radius > 0.0
    r2 = comm.radius * comm.radius
    # without jitter every message of step k arrives in the same slot, or expires
    s_fixed = _slot_after(k, comm.tau, h, nb) if comm.tau <= comm.max_delay else -1
    ks = k - comm.n_self
    status = -1
    VROW = comm.VROW
    r_next = 0  # compact: the first row of the next agent's view
    e_next = 0  # compact: its first graph entry
    # under a proximity law every agent may hear every other: with Bernoulli loss and
    # one delay, every receiver's links are handled all at once
    bulk = prox and compact and loss == 1 and jitter == 0
    if bulk:
        r_next = _proximity_views(k, t, comm, q, p)
    for i in range(0 if bulk else n):
        if HOST[i] != 1:
            continue
        # own row: compact the first of the agent's view, else i
        me = r_next if compact else i
        eb = e_next if compact else 0
        _own_row(i, me, q, p, ks, comm.n_self, comm.X0, HIST, VQ, VP)
        cnt = 0
        if prox:
            e0, e1 = 0, n
        else:
            e0, e1 = net.indptr[i], net.indptr[i + 1]
        for e in range(e0, e1):
            j = e if prox else net.indices[e]
            if j == i:
                continue
            lk = i * n + j
            # send: the message of step k is lost, expires, or is due at slot s
            if TICK[j]:
                SENT[lk] += 1
                lost = False
                if loss == 1:
                    if p_loss > 0.0:
                        lost = _draw(LB[0, lk], k) < p_loss
                else:
                    u = _draw(LB[1, lk], k)
                    if GE[lk] == 0:
                        if u < comm.p_gb:
                            GE[lk] = 1
                    elif u < comm.p_bg:
                        GE[lk] = 0
                    pl = comm.p_bad if GE[lk] == 1 else comm.p_good
                    lost = _draw(LB[0, lk], k) < pl
                if lost:
                    LOST[lk] += 1
                else:
                    s = s_fixed
                    if jitter != 0:
                        delay = comm.tau
                        if jitter == 1:
                            delay += comm.scale * _draw(LB[2, lk], k)
                        else:
                            delay -= comm.scale * math.log(_draw(LB[2, lk], k))
                        s = _slot_after(k, delay, h, nb) if delay <= comm.max_delay else -1
                    if s < 0:
                        EXPIRED[lk] += 1
                    elif jitter == 0 or ARR[s, lk] < k:  # (without jitter k is the newest)
                        ARR[s, lk] = k
            # receive: the freshest message due now replaces an older held one
            a = ARR[slot, lk]
            if a >= 0:
                ARR[slot, lk] = -1
                if 0 <= k - a < nb:  # (an entry older than the ring: a leftover of a switch)
                    if a > HS[lk]:
                        HS[lk] = a
                        ia = slot - (k - a)  # a's slot, a % nb
                        if ia < 0:
                            ia += nb
                        for c in range(2 * dim):
                            HX[c, lk] = HIST[ia, c, j]
                    else:
                        STALE[lk] += 1
            hs = HS[lk]
            if hs < 0:  # not heard from yet: absent
                continue
            age = t - hs * h
            AGE_SUM[lk] += age
            AGE_N[lk] += 1
            if age > AGE_MAX[lk]:
                AGE_MAX[lk] = age
            # view: the held message, or extrapolated; within the radius for proximity
            dt = age if hold == 1 else 0.0
            if prox:
                d2 = 0.0
                for a in range(dim):
                    dq = HX[a, lk] + dt * HX[dim + a, lk] - VQ[me, a]
                    d2 += dq * dq
                if not d2 < r2:
                    continue
            row = me + cnt + 1 if compact else j
            for a in range(dim):
                VQ[row, a] = HX[a, lk] + dt * HX[dim + a, lk]
                VP[row, a] = HX[dim + a, lk]
            CI[eb + cnt] = row
            CJ[eb + cnt] = j
            CW[eb + cnt] = 1.0 if prox else net.weights[e]
            cnt += 1
        if compact:
            r_next, e_next = _close_view(CP, VROW, i, me, eb, cnt)
        else:
            for r in range(n + 1):
                CP[r] = 0 if r <= i else cnt
            st = law_accel(t, VQ, VP, net.prm, CP, CI, CW, lead, OUT)  # noqa: F821
            if st >= 0 and status < 0:
                status = st
            for a in range(dim):
                out[i, a] = OUT[i, a]
    if compact and r_next > 0:
        # one evaluation of the law over every agent's view: the graph is block-diagonal,
        # each block's first row the only one with entries, so that row's result is the
        # block's alone, bit for bit
        st = law_accel(  # noqa: F821
            t, VQ[:r_next], VP[:r_next], net.prm, CP[: r_next + 1], CI, CW, lead, OUT[:r_next]
        )
        if st >= 0:
            # the failure as each agent's view alone reports it, agents in order: the
            # first failing agent, its view's row 0 (the agent) or a neighbour
            for i in range(n):
                if HOST[i] != 1 or status >= 0:
                    continue
                me = VROW[i]
                eb = CP[me]
                cnt = CP[me + 1] - eb
                ptr = np.full(cnt + 2, cnt, np.int64)
                ptr[0] = 0
                st = law_accel(  # noqa: F821
                    t, VQ[me : me + cnt + 1], VP[me : me + cnt + 1], net.prm, ptr,
                    CI[eb : eb + cnt] - me, CW[eb : eb + cnt].copy(), lead,
                    OUT[me : me + cnt + 1],
                )  # fmt: skip
                if st >= 0:
                    status = i if st == 0 else CJ[eb + st - 1]
        for i in range(n):
            if HOST[i] == 1:
                for a in range(dim):
                    out[i, a] = OUT[VROW[i], a]
    return status, net


def comm_advance(net, comm, q, p, t, h, method, uc):
    """Advance the ideal agents over ``h`` with ``u^c`` held (exact for the double
    integrator; ``method`` Euler: semi-implicit Euler, as the perfect network's)."""
    n, dim = q.shape
    if method == EULER:
        for i in range(n):
            if comm.HOST[i] != 1:
                continue
            for a in range(dim):
                p[i, a] += h * uc[i, a]
                q[i, a] += h * p[i, a]
    else:
        hh = 0.5 * h * h
        for i in range(n):
            if comm.HOST[i] != 1:
                continue
            for a in range(dim):
                q[i, a] += h * p[i, a] + hh * uc[i, a]
                p[i, a] += h * uc[i, a]
    return -1, net


# ----------------------------------------------------------------- sensors and actuators


@dataclass(frozen=True)
class SensorModel:
    """Seeded Gaussian noise on what each tracker measures.

    Parameters
    ----------
    sigma_q, sigma_v : float
        Standard deviations of the noise on the measured position [m] and velocity
        [m/s], independent per agent, axis and step, ``>= 0``.
    seed : int
    """

    sigma_q: float = 0.0
    sigma_v: float = 0.0
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "sigma_q", _nonneg("sigma_q", self.sigma_q))
        object.__setattr__(self, "sigma_v", _nonneg("sigma_v", self.sigma_v))
        object.__setattr__(self, "seed", _seed("seed", self.seed))

    @property
    def is_exact(self) -> bool:
        return self.sigma_q == 0.0 and self.sigma_v == 0.0

    def state(self) -> SensorState:
        return SensorState(self.sigma_q, self.sigma_v, self.seed)


class SensorState(NamedTuple):
    """Noise standard deviations and seed, compiled."""

    sigma_q: float
    sigma_v: float
    seed: int


def no_sensor_noise(k, i, y, sens):
    """Exact measurements: ``y`` is left as it is."""
    return None


@register_jitable
def _gauss(seed, i, a, k):
    # Box-Muller from two counter draws (the cosine branch)
    u1 = uniform01(seed, 4, i, 2 * a, k)
    u2 = uniform01(seed, 4, i, 2 * a + 1, k)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def gaussian_sensor_noise(k, i, y, sens):
    """Add noise to agent ``i``'s measurement ``y = (v, q)`` of step ``k``."""
    dim = y.shape[0] // 2
    for a in range(dim):
        y[a] += sens.sigma_v * _gauss(sens.seed, i, a, k)
        y[dim + a] += sens.sigma_q * _gauss(sens.seed, i, dim + a, k)


@dataclass(frozen=True)
class ActuatorModel:
    """Actuator limits of the real agents, per input component.

    Parameters
    ----------
    u_max : float, optional
        Saturation ``|u_a| <= u_max`` (``None``: none).
    rate_max : float, optional
        Rate limit ``|u_a(t + h) - u_a(t)| <= rate_max h`` of the applied input
        (``None``: none); the applied input starts at zero.
    """

    u_max: float | None = None
    rate_max: float | None = None

    def __post_init__(self):
        for name in ("u_max", "rate_max"):
            v = getattr(self, name)
            if v is not None:
                v = finite_float(name, v)
                if v <= 0.0:
                    raise ValidationError(describe(name, "a limit > 0 (or None)", v))
                object.__setattr__(self, name, v)

    @property
    def is_ideal(self) -> bool:
        return self.u_max is None and self.rate_max is None

    def state(self, n: int, dim: int, h: float) -> ActuatorState:
        return ActuatorState(
            math.inf if self.u_max is None else self.u_max,
            math.inf if self.rate_max is None else self.rate_max * h,
            np.zeros((n, dim)),
            np.zeros((n, dim)),
        )


class ActuatorState(NamedTuple):
    """Saturation, the largest change per step, the last applied inputs ``UL`` and the
    output ``UO``."""

    u_max: float
    du_max: float
    UL: np.ndarray
    UO: np.ndarray


def no_actuator(k, u, act):
    """Ideal actuators: the agents receive ``u`` itself."""
    return u


def limited_actuator(k, u, act):
    """Saturate ``u`` at ``u_max`` and limit its change per step to ``du_max``."""
    n, dim = u.shape
    UL = act.UL
    UO = act.UO
    for i in range(n):
        for a in range(dim):
            v = min(max(u[i, a], -act.u_max), act.u_max)
            v = min(max(v, UL[i, a] - act.du_max), UL[i, a] + act.du_max)
            UO[i, a] = v
            UL[i, a] = v
    return UO


class Imperfections(NamedTuple):
    """The network, the sensors and the actuators, as the loop reads them (``comm`` is
    ``0`` for the perfect network, whose kernels do not read it)."""

    comm: CommState | int
    sensor: SensorState
    actuator: ActuatorState


def network_stats(comm: CommState, n: int) -> dict:
    """Per-link and total counts of a run's network, and the age of information.

    Returns a dict of ``(N, N)`` arrays (row: receiver, column: sender) ``sent``,
    ``lost``, ``expired``, ``stale``, ``delivered``, ``mean_age`` and ``max_age``
    (NaN on a link that never held a message), and the totals ``delivery_ratio``,
    ``mean_age`` (over every link's samples) and ``max_age``.
    """
    sq = lambda a: np.asarray(a).reshape(n, n)  # noqa: E731
    sent, lost, expired = sq(comm.SENT), sq(comm.LOST), sq(comm.EXPIRED)
    delivered = sent - lost - expired
    cnt = sq(comm.AGE_N)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_age = np.where(cnt > 0, sq(comm.AGE_SUM) / np.maximum(cnt, 1), np.nan)
    max_age = np.where(cnt > 0, sq(comm.AGE_MAX), np.nan)
    total = int(sent.sum())
    return {
        "sent": sent,
        "lost": lost,
        "expired": expired,
        "stale": sq(comm.STALE),
        "delivered": delivered,
        "mean_age": mean_age,
        "max_age": max_age,
        "delivery_ratio": float(delivered.sum() / total) if total else float("nan"),
        "mean_age_total": float(sq(comm.AGE_SUM).sum() / cnt.sum()) if cnt.sum() else float("nan"),
        "max_age_total": float(np.nanmax(max_age)) if cnt.sum() else float("nan"),
    }
