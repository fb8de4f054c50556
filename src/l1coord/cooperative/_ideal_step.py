"""A small compiled integrator for ideal networks (double integrators under a cooperative law).

This serves the ideal-network scenarios, the tests and benchmarks of
:mod:`l1coord.cooperative`, and the chapter-5 framework (which advances the
ideal network step by step with :func:`ideal_accel` and :func:`ideal_advance`);
the general engine lives in :mod:`l1coord.sim`.  Everything here is a plain
function on arrays (registered with ``register_jitable``).  The compiled
:func:`integrate` (:func:`compiled_integrator`) is built by
:func:`l1coord.sim.codegen.compile_loop`: one generated module whose name
carries a hash of all l1coord sources and the library versions, compiled with
``cache=True``, so a new process loads it from Numba's on-disk cache and an
edited library never gets stale machine code.

Per step of length ``h`` (semi-implicit Euler ``p += h u(t, q, p); q += h p``, or
classical RK4 on ``(q, p)``), at every force evaluation:

* for a proximity law the CSR neighbour structure is recomputed from the stage
  positions (:func:`l1coord.cooperative.neighbors.proximity_auto`; the alpha
  forces vanish smoothly at ``r``, so the field is continuous), and the alpha
  terms are evaluated once per unordered pair
  (:func:`l1coord.cooperative.flocking.flocking_symmetric_accel`, equal to the
  per-law kernel to the last bit);
* the virtual leader is evaluated exactly, ``q_r(t) = q_r0 + p_r0 tau + a_r tau^2/2``,
  ``p_r(t) = p_r0 + a_r tau`` (constant acceleration, ``tau = t - t0``);
* a kernel return ``>= 0`` (a collision) stops the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from .._budget import check_recording, check_steps
from .._validate import as_array, positive, positive_int, steps_per
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..graphs import FixedTopology, ProximityTopology, SwitchingTopology
from .consensus import consensus_accel, leader_consensus_accel
from .flocking import (
    check_states,
    flocking_alpha_accel,
    flocking_beta_accel,
    flocking_fixed_accel,
    flocking_gamma_accel,
    flocking_symmetric_accel,
)
from .formation import formation_accel
from .neighbors import cell_list_work_size, proximity_auto

__all__ = [
    "accel_dispatch",
    "ideal_accel",
    "ideal_advance",
    "integrate",
    "compiled_integrator",
    "IdealRun",
    "simulate_ideal",
    "EULER",
    "RK4",
    "STATUS_OK",
    "STATUS_COLLISION",
    "STATUS_NONFINITE",
]

EULER, RK4 = 0, 1
STATUS_OK, STATUS_COLLISION, STATUS_NONFINITE = 0, 1, 2


@register_jitable
def accel_dispatch(law_id, t, q, p, prm, indptr, indices, weights, leader, out):
    """Call the kernel of law ``law_id`` (the laws' ``law_id`` class attributes)."""
    if law_id == 0:
        return flocking_alpha_accel(t, q, p, prm, indptr, indices, weights, leader, out)
    if law_id == 1:
        return flocking_gamma_accel(t, q, p, prm, indptr, indices, weights, leader, out)
    if law_id == 2:
        return flocking_beta_accel(t, q, p, prm, indptr, indices, weights, leader, out)
    if law_id == 3:
        return flocking_fixed_accel(t, q, p, prm, indptr, indices, weights, leader, out)
    if law_id == 4:
        return consensus_accel(t, q, p, prm, indptr, indices, weights, leader, out)
    if law_id == 5:
        return leader_consensus_accel(t, q, p, prm, indptr, indices, weights, leader, out)
    return formation_accel(t, q, p, prm, indptr, indices, weights, leader, out)


@register_jitable
def _leader_at(leader0, t0, t, buf):
    dim = buf.shape[0] // 3
    tau = t - t0
    for k in range(dim):
        acc = leader0[2 * dim + k]
        vel = leader0[dim + k]
        buf[k] = leader0[k] + vel * tau + 0.5 * acc * tau * tau
        buf[dim + k] = vel + acc * tau
        buf[2 * dim + k] = acc


@register_jitable
def _evaluate(law_id, t, q, p, prm, radius, work, indptr, indices, weights, leader0, t0, lead, out):
    if radius > 0.0:
        nnz = proximity_auto(q, radius, work, indptr, indices, weights)
        if nnz > indices.shape[0]:
            indices = np.empty(2 * nnz, dtype=np.int64)
            weights = np.empty(2 * nnz, dtype=np.float64)
            proximity_auto(q, radius, work, indptr, indices, weights)
    _leader_at(leader0, t0, t, lead)
    if radius > 0.0 and law_id <= 2:
        # the disk graph just computed is symmetric with unit weights: each pair once
        status = flocking_symmetric_accel(law_id, t, q, p, prm, indptr, indices, weights, lead, out)
    else:
        status = accel_dispatch(law_id, t, q, p, prm, indptr, indices, weights, lead, out)
    return status, indices, weights


@register_jitable
def ideal_advance(
    law_id,
    prm,
    radius,
    work,
    indptr,
    indices,
    weights,
    q,
    p,
    leader0,
    t0,
    t,
    h,
    method,
    lead,
    a1,
    a2,
    a3,
    a4,
    qs,
    ps,
    vs,
):
    """Advance ``(q, p)`` in place over one step ``h`` from ``t``.

    ``a1`` must hold the accelerations at ``(t, q, p)`` (from :func:`ideal_accel`);
    ``a2..a4, qs, ps, vs`` are scratch arrays of the shape of ``q``.  Returns
    ``(status, indices, weights)``: ``status`` is -1, or the first agent found in
    collision at a stage; the CSR buffers are returned because they may grow.
    """
    n, dim = q.shape
    if method == EULER:
        for i in range(n):
            for k in range(dim):
                p[i, k] += h * a1[i, k]
                q[i, k] += h * p[i, k]
    else:
        for i in range(n):
            for k in range(dim):
                qs[i, k] = q[i, k] + 0.5 * h * p[i, k]
                ps[i, k] = p[i, k] + 0.5 * h * a1[i, k]
        st, indices, weights = _evaluate(
            law_id,
            t + 0.5 * h,
            qs,
            ps,
            prm,
            radius,
            work,
            indptr,
            indices,
            weights,
            leader0,
            t0,
            lead,
            a2,
        )
        if st >= 0:
            return st, indices, weights
        for i in range(n):
            for k in range(dim):
                vs[i, k] = ps[i, k]  # v2
                qs[i, k] = q[i, k] + 0.5 * h * ps[i, k]
                ps[i, k] = p[i, k] + 0.5 * h * a2[i, k]
        st, indices, weights = _evaluate(
            law_id,
            t + 0.5 * h,
            qs,
            ps,
            prm,
            radius,
            work,
            indptr,
            indices,
            weights,
            leader0,
            t0,
            lead,
            a3,
        )
        if st >= 0:
            return st, indices, weights
        for i in range(n):
            for k in range(dim):
                # accumulate the velocity increment: v1 + 2 v2 + 2 v3 (v3 = ps)
                vs[i, k] = p[i, k] + 2.0 * vs[i, k] + 2.0 * ps[i, k]
                qs[i, k] = q[i, k] + h * ps[i, k]
                ps[i, k] = p[i, k] + h * a3[i, k]
        st, indices, weights = _evaluate(
            law_id,
            t + h,
            qs,
            ps,
            prm,
            radius,
            work,
            indptr,
            indices,
            weights,
            leader0,
            t0,
            lead,
            a4,
        )
        if st >= 0:
            return st, indices, weights
        for i in range(n):
            for k in range(dim):
                q[i, k] += h / 6.0 * (vs[i, k] + ps[i, k])
                p[i, k] += h / 6.0 * (a1[i, k] + 2.0 * a2[i, k] + 2.0 * a3[i, k] + a4[i, k])
    return -1, indices, weights


@register_jitable
def ideal_accel(
    law_id, t, q, p, prm, radius, work, indptr, indices, weights, leader0, t0, lead, out
):
    """Accelerations ``u^c(t, q, p)`` of the ideal network into ``out``.

    For a proximity law the neighbour graph is recomputed from ``q``; the leader
    is evaluated exactly at ``t``.  Returns ``(status, indices, weights)`` as
    :func:`ideal_advance`.
    """
    return _evaluate(
        law_id, t, q, p, prm, radius, work, indptr, indices, weights, leader0, t0, lead, out
    )


@register_jitable
def integrate(
    law_id,
    prm,
    radius,
    indptr,
    indices,
    weights,
    q,
    p,
    leader0,
    t0,
    h,
    n_steps,
    method,
    record_every,
    q_rec,
    p_rec,
    info,
):
    """Integrate an ideal network in place.

    Parameters
    ----------
    law_id : int
        Law selector of :func:`accel_dispatch`.
    prm : float64 array
        The law's ``pack()``.
    radius : float
        Proximity radius (> 0: recompute the disk graph at every evaluation into the
        buffers ``indptr (N+1,)``, ``indices``, ``weights``, grown when needed);
        ``<= 0``: ``(indptr, indices, weights)`` is a fixed CSR graph.
    q, p : (N, dim) float64
        Initial state; overwritten with the final one.
    leader0 : (3 dim,) float64
        Leader ``[q_r, p_r, a_r]`` at ``t0``.
    t0, h : float
        Start time and step.
    n_steps, method, record_every : int
        Steps, :data:`EULER` or :data:`RK4`, recording stride.
    q_rec, p_rec : (n_steps // record_every + 1, N, dim) float64, out
        Recorded states (row 0 is the initial state).
    info : (4,) int64, out
        ``[status, steps done, agent (or -1), rows recorded]``.
    """
    n, dim = q.shape
    wn = cell_list_work_size(n, dim) if radius > 0.0 else 1
    work = np.zeros(wn, dtype=np.int64)
    lead = np.empty(leader0.shape[0])
    a1 = np.empty_like(q)
    a2 = np.empty_like(q)
    a3 = np.empty_like(q)
    a4 = np.empty_like(q)
    qs = np.empty_like(q)
    ps = np.empty_like(q)
    vs = np.empty_like(q)
    q_rec[0, :, :] = q
    p_rec[0, :, :] = p
    rec = 1
    status = STATUS_OK
    agent = -1
    done = 0
    for step in range(n_steps):
        t = t0 + step * h
        st, indices, weights = _evaluate(
            law_id, t, q, p, prm, radius, work, indptr, indices, weights, leader0, t0, lead, a1
        )
        if st >= 0:
            status, agent = STATUS_COLLISION, st
            break
        st, indices, weights = ideal_advance(
            law_id,
            prm,
            radius,
            work,
            indptr,
            indices,
            weights,
            q,
            p,
            leader0,
            t0,
            t,
            h,
            method,
            lead,
            a1,
            a2,
            a3,
            a4,
            qs,
            ps,
            vs,
        )
        if st >= 0:
            status, agent = STATUS_COLLISION, st
            break
        done = step + 1
        bad = -1
        for i in range(n):
            for k in range(dim):
                if not (math.isfinite(q[i, k]) and math.isfinite(p[i, k])):
                    bad = i
        if bad >= 0:
            status, agent = STATUS_NONFINITE, bad
            break
        if done % record_every == 0:
            q_rec[rec, :, :] = q
            p_rec[rec, :, :] = p
            rec += 1
    if status == STATUS_OK:
        st, indices, weights = _evaluate(
            law_id,
            t0 + done * h,
            q,
            p,
            prm,
            radius,
            work,
            indptr,
            indices,
            weights,
            leader0,
            t0,
            lead,
            a1,
        )
        if st >= 0:
            status, agent = STATUS_COLLISION, st
    info[0] = status
    info[1] = done
    info[2] = agent
    info[3] = rec


_JIT: dict = {}

_TEMPLATE = """
@njit(cache=True)
def run(law_id, prm, radius, indptr, indices, weights, q, p, leader0, t0, h, n_steps, method,
        record_every, q_rec, p_rec, info):
    integrate(law_id, prm, radius, indptr, indices, weights, q, p, leader0, t0, h, n_steps,
              method, record_every, q_rec, p_rec, info)
"""


def compiled_integrator():
    """The compiled :func:`integrate`, same arguments, cached on disk across processes.

    Built once per process by :func:`l1coord.sim.codegen.compile_loop` (module
    ``l1coord_loop_ideal_<hash>`` under ``$L1COORD_CACHE_DIR``, machine code in
    Numba's cache under ``$NUMBA_CACHE_DIR``).  The first call with a new set of
    argument types compiles (about ten seconds for all seven laws) or loads the
    cached machine code (a fraction of a second).
    """
    if "integrate" not in _JIT:
        from ..sim.codegen import Kernel, compile_loop

        module = compile_loop(
            _TEMPLATE,
            {"integrate": Kernel(func=integrate, role="ideal-network integrator")},
            name="ideal",
        )
        _JIT["integrate"] = module.run
    return _JIT["integrate"]


def _integrator(compiled: bool):
    return compiled_integrator() if compiled else integrate


@dataclass(frozen=True, eq=False)
class IdealRun:
    """Result of :func:`simulate_ideal`.

    Attributes
    ----------
    t : (T,) ndarray
    q, p : (T, N, dim) ndarray
    leader : (T, 3 dim) ndarray
        ``[q_r, p_r, a_r]`` at the recorded times.
    status : str
        ``"ok"``, ``"collision"`` or ``"non-finite"``.
    time : float
        Time reached (the time of the event when it stopped early).
    agent : int
        Agent of the event, or -1.
    """

    t: np.ndarray
    q: np.ndarray
    p: np.ndarray
    leader: np.ndarray
    status: str
    time: float
    agent: int


_STATUS_NAMES = {STATUS_OK: "ok", STATUS_COLLISION: "collision", STATUS_NONFINITE: "non-finite"}


def _leader_array(leader, dim: int) -> np.ndarray:
    if leader is None:
        return np.zeros(3 * dim)
    arr = as_array("leader", leader)
    if arr.shape in ((2, dim), (3, dim)):
        out = np.zeros((3, dim))
        out[: arr.shape[0]] = arr
        return out.ravel()
    if arr.shape == (3 * dim,):
        return arr.copy()
    raise ShapeError(
        describe(
            "leader",
            f"shape (2, {dim}), (3, {dim}) or ({3 * dim},): position, velocity[, acceleration]",
            f"shape {arr.shape}",
        )
    )


def simulate_ideal(
    law,
    q0,
    p0,
    *,
    topology,
    t_final: float,
    h: float,
    leader=None,
    method: str = "rk4",
    record_every: int = 1,
    compiled: bool = True,
    max_memory: int | str | None = None,
) -> IdealRun:
    """Simulate an ideal network ``q' = p``, ``p' = u(t, q, p)`` under ``law``.

    Parameters
    ----------
    law
        A law of :mod:`l1coord.cooperative` (its ``validate`` checks the states and graph).
    q0, p0 : (N, dim) array_like
    topology : FixedTopology, ProximityTopology or SwitchingTopology
        Proximity laws (Algorithms 1-3) need the proximity graph of their range
        ``r``; the other laws a fixed graph or a schedule, whose switching times
        must be multiples of ``h``.
    t_final, h : float
        Horizon (a multiple of ``h``) and step.
    leader : array_like, optional
        Virtual leader ``[q_r, p_r]`` or ``[q_r, p_r, a_r]`` at ``t = 0`` (rows
        of length ``dim``, or flat ``3 dim``); zero by default.
    method : {"rk4", "euler"}
        Classical RK4, or semi-implicit Euler.
    record_every : int
        Recording stride (every step by default).
    compiled : bool
        Use the ``numba.njit`` integrator (default) or the same code as plain Python.
    max_memory : int or str, optional
        Budget for the recorded trajectory, in bytes or as ``"8G"``; a run that
        would record more is refused before allocating (default: half the
        available memory; see ``l1coord._budget``).
    """
    if not hasattr(law, "law_id") or not hasattr(law, "pack"):
        raise ParameterTypeError(
            describe("law", "a cooperative law of l1coord.cooperative", type(law).__name__)
        )
    law.validate(q0, p0, topology)
    q, p = check_states(q0, p0)
    q, p = np.array(q, order="C"), np.array(p, order="C")
    n, dim = q.shape
    h = positive("h", h)
    check_steps("t_final", positive("t_final", t_final), h)
    n_steps = steps_per("t_final", t_final, h)
    record_every = positive_int("record_every", record_every)
    # q and p recorded per segment, then joined (twice the trajectory), and the leader
    check_recording(
        n_steps // record_every + 1,
        1 + 4 * n * dim + 3 * dim,
        max_memory=max_memory,
        what="the ideal-network run",
    )
    methods = {"rk4": RK4, "euler": EULER}
    if method not in methods:
        raise ValidationError(describe("method", "'rk4' or 'euler'", method))
    lead0 = _leader_array(leader, dim)
    prm = np.ascontiguousarray(law.pack(), dtype=np.float64)

    if law.proximity_radius is not None:
        segments = [(0, n_steps, None)]
    elif isinstance(topology, FixedTopology):
        segments = [(0, n_steps, topology)]
    elif isinstance(topology, SwitchingTopology):
        starts = [0]
        for tk in topology.times[1:]:
            ratio = tk / h
            k = int(round(ratio))
            if abs(ratio - k) > 1e-9 * max(1.0, ratio):
                raise ValidationError(
                    describe("topology.times", f"multiples of h = {h!r}", topology.times.tolist())
                )
            starts.append(k)
        segments = []
        for idx, s in enumerate(starts):
            e = starts[idx + 1] if idx + 1 < len(starts) else n_steps
            s, e = min(s, n_steps), min(e, n_steps)
            if e > s:
                segments.append((s, e, topology.graphs[idx]))
    elif isinstance(topology, ProximityTopology):
        raise ParameterTypeError(
            describe("topology", "a FixedTopology or SwitchingTopology", "ProximityTopology")
        )
    else:
        raise ParameterTypeError(
            describe(
                "topology",
                "a FixedTopology, ProximityTopology or SwitchingTopology",
                type(topology).__name__,
            )
        )
    if len(segments) > 1:
        for s, e, _ in segments:
            if (e - s) % record_every:
                raise ValidationError(
                    describe(
                        "record_every",
                        "a divisor of every segment's step count of the schedule",
                        record_every,
                    )
                )

    fn = _integrator(compiled)
    qs_all, ps_all = [q.copy()], [p.copy()]
    info = np.zeros(4, dtype=np.int64)
    status, agent, done_total = STATUS_OK, -1, 0
    for s, e, graph in segments:
        seg_steps = e - s
        t0 = s * h
        lead_t0 = _leader_at_py(lead0, t0, dim)
        if graph is None:
            indptr = np.zeros(n + 1, dtype=np.int64)
            indices = np.zeros(16 * n, dtype=np.int64)
            weights = np.zeros(16 * n, dtype=np.float64)
            radius = float(law.proximity_radius)
        else:
            indptr, indices, weights = graph.csr()
            if indices.size == 0:
                indices, weights = np.zeros(1, np.int64), np.zeros(1)
            radius = 0.0
        n_rec = seg_steps // record_every + 1
        q_rec = np.zeros((n_rec, n, dim))
        p_rec = np.zeros((n_rec, n, dim))
        fn(
            law.law_id,
            prm,
            radius,
            indptr,
            indices,
            weights,
            q,
            p,
            lead_t0,
            t0,
            h,
            seg_steps,
            methods[method],
            record_every,
            q_rec,
            p_rec,
            info,
        )
        rows = int(info[3])
        qs_all.append(q_rec[1:rows])
        ps_all.append(p_rec[1:rows])
        done_total = s + int(info[1])
        if info[0] != STATUS_OK:
            status, agent = int(info[0]), int(info[2])
            break
    qs = np.concatenate([x.reshape(-1, n, dim) for x in qs_all])
    ps = np.concatenate([x.reshape(-1, n, dim) for x in ps_all])
    t = np.arange(qs.shape[0]) * (record_every * h)
    lead_rec = np.stack([_leader_at_py(lead0, tk, dim) for tk in t])
    return IdealRun(
        t=t,
        q=qs,
        p=ps,
        leader=lead_rec,
        status=_STATUS_NAMES[status],
        time=done_total * h,
        agent=agent,
    )


def _leader_at_py(leader0: np.ndarray, t: float, dim: int) -> np.ndarray:
    buf = np.empty(3 * dim)
    _leader_at(leader0, 0.0, t, buf)
    return buf
