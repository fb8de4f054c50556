"""The fixed-step hybrid simulation engine.

:func:`simulate` runs one closed loop -- a plant, a controller and a
reference -- as one compiled loop (see :mod:`l1coord.sim.codegen` and
docs/kernels.md for the kernel interface and the hybrid timing):

* continuous plant states by RK4 (``method="rk4"``, default) or Euler with a
  fixed step ``h``, the control held over each step; plants with an exact
  discretisation (:class:`l1coord.models.LinearPlant`) also take ``"exact"``;
* the controller's linear parts stepped exactly (zero-order hold);
* the controller's discrete update (the piecewise-constant adaptive law) every
  ``T_s``, which must be an integer multiple of ``h``;
* optionally an input delay ``tau`` between controller output and plant input
  (``input_delay``; a ring buffer of ``u`` in the compiled loop, see
  :mod:`l1coord.sim.templates` for the interpolation of a fractional step).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from .._budget import check_recording, check_steps
from .._validate import positive, positive_int, progress_callback, steps_per
from ..errors import (
    ParameterTypeError,
    ShapeError,
    SimulationError,
    ValidationError,
    describe,
)
from .codegen import (
    Kernel,
    compile_loop,
    first_call,
    jit_disabled,
    runtime_error,
    trial_call,
    user_kernels,
)
from .driver import chunks, warm_up
from .result import SimulationResult, Status, versions
from .templates import SINGLE_LOOP, STEPPER_NAMES, delay_steps, single_loop_kernels

__all__ = ["simulate", "simulate_batch", "build_loop", "CompiledLoop", "METHODS"]

METHODS = STEPPER_NAMES


@dataclass(frozen=True)
class CompiledLoop:
    """The generated module of one closed-loop structure (plant, controller, reference, stepper)."""

    module: ModuleType
    kernels: dict
    method: str


def _loop_kernels(plant, controller, reference, method: str) -> dict[str, Kernel]:
    kernels = {
        "plant_f": plant.derivative_kernel(),
        "plant_g": plant.output_kernel(),
        "reference": reference.kernel(),
    }
    kernels.update(controller.kernels())
    if method == "exact":
        ex = plant.exact_step_kernel()
        if ex is None:
            raise ValidationError(
                describe(
                    "method",
                    f"one of 'rk4', 'euler' (plant {type(plant).__name__} has no exact stepper)",
                    method,
                )
            )
        kernels["plant_exact"] = ex
    return kernels


def build_loop(
    plant, controller, reference, *, method: str = "rk4", delay: bool = False
) -> CompiledLoop:
    """Generate (or fetch from the cache) the compiled loop of one closed-loop structure.

    ``delay=True`` builds the loop with the input delay line.
    """
    if method not in STEPPER_NAMES:
        raise ValidationError(describe("method", f"one of {list(STEPPER_NAMES)}", method))
    kernels = _loop_kernels(plant, controller, reference, method)
    kernels.update(single_loop_kernels(method, plant.n_states, delay))
    name = f"{type(plant).__name__}_{type(controller).__name__}_{method}".lower()
    if delay:
        name += "_delayed"
    module = compile_loop(SINGLE_LOOP, kernels, name=name)
    return CompiledLoop(module=module, kernels=kernels, method=method)


def _check_sizes(plant, controller, reference) -> None:
    for attr in ("n_states", "n_inputs", "n_outputs", "params", "x0"):
        if not hasattr(plant, attr):
            raise ParameterTypeError(
                describe("plant", f"a plant with attribute {attr!r}", type(plant).__name__)
            )
    if plant.n_inputs != controller.n_inputs:
        raise ShapeError(
            describe(
                "controller", f"{plant.n_inputs} control inputs (as the plant)", controller.n_inputs
            )
        )
    if plant.n_outputs != controller.n_outputs:
        raise ShapeError(
            describe(
                "controller",
                f"{plant.n_outputs} measured outputs (as the plant)",
                controller.n_outputs,
            )
        )
    if reference.size != controller.n_ref:
        raise ShapeError(describe("reference", f"{controller.n_ref} channels", reference.size))
    if not np.all(np.isfinite(plant.x0)):
        raise ValidationError(describe("plant.x0", "finite initial states", plant.x0))


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _signatures(plant, controller, reference) -> dict:
    from numba import float64

    v = float64[::1]
    return {
        "plant_f": (float64, v, v, v, v),
        "plant_g": (float64, v, v, v),
        "reference": (float64, v, v),
    }


@dataclass
class _Workspace:
    """Arrays of ``R`` runs of one loop structure (leading axis: run)."""

    x: np.ndarray
    cs: np.ndarray
    p: np.ndarray
    pc: np.ndarray
    pr: np.ndarray
    y: np.ndarray
    u: np.ndarray
    ref: np.ndarray
    T: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    R: np.ndarray
    CS: np.ndarray
    info: np.ndarray
    ubuf: np.ndarray | None = None
    dly: np.ndarray | None = None

    def run_args(self, r: int | None) -> tuple:
        arrays = (
            self.x,
            self.cs,
            self.p,
            self.pc,
            self.pr,
            self.y,
            self.u,
            self.ref,
            self.T,
            self.X,
            self.Y,
            self.U,
            self.R,
            self.CS,
            self.info,
        )
        arrays += (self.ubuf, self.dly)
        return arrays if r is None else tuple(a[r] for a in arrays)


def _stack(name: str, rows: list[np.ndarray]) -> np.ndarray:
    sizes = {r.size for r in rows}
    if len(sizes) != 1:
        raise ShapeError(
            describe(
                name,
                "parameter vectors of one size across the batch (runs of one loop structure)",
                sorted(sizes),
            )
        )
    return np.ascontiguousarray(np.stack(rows), dtype=np.float64)


def _check_size(case, runs: int, n_steps: int, record_every: int, max_memory) -> None:
    """Refuse, before compiling or allocating, records above the memory budget."""
    plant, controller, reference = case
    per_record = (
        1 + plant.n_states + plant.n_outputs + plant.n_inputs + reference.size + controller.n_state
    )
    check_recording(
        n_steps // record_every + 1,
        per_record,
        runs=runs,
        max_memory=max_memory,
        what=f"the batch of {runs} runs" if runs > 1 else "the simulation",
    )


def _workspace(cases, h: float, method: str, n_steps: int, record_every: int) -> _Workspace:
    plant, controller, reference = cases[0]
    R_ = len(cases)
    n, m_u, m_y = plant.n_states, plant.n_inputs, plant.n_outputs
    n_rec = n_steps // record_every + 1
    nan = np.nan
    return _Workspace(
        x=_stack("plant.x0", [_f64(c[0].x0) for c in cases]),
        cs=np.zeros((R_, controller.n_state)),
        p=_stack(
            "plant.params",
            [_f64(c[0].exact_step_params(h) if method == "exact" else c[0].params) for c in cases],
        ),
        pc=_stack("controller", [_f64(c[1].pack(h)) for c in cases]),
        pr=_stack("reference", [_f64(c[2].pack()) for c in cases]),
        y=np.zeros((R_, m_y)),
        u=np.zeros((R_, m_u)),
        ref=np.zeros((R_, reference.size)),
        T=np.full((R_, n_rec), nan),
        X=np.full((R_, n_rec, n), nan),
        Y=np.full((R_, n_rec, m_y), nan),
        U=np.full((R_, n_rec, m_u), nan),
        R=np.full((R_, n_rec, reference.size), nan),
        CS=np.full((R_, n_rec, controller.n_state), nan),
        info=np.zeros((R_, 3), dtype=np.int64),
        ubuf=np.zeros((R_, 1, 1)),
        dly=np.zeros((R_, 2)),
    )


def _delay_line(ws: _Workspace, taus: list[float], h: float, n_inputs: int) -> None:
    """Attach the ring buffer and the ``(n, a)`` of each run's delay to ``ws``."""
    steps = [delay_steps(tau, h) for tau in taus]
    n_buf = max(n for n, _ in steps) + 2
    ws.ubuf = np.zeros((len(taus), n_buf, n_inputs))
    ws.dly = np.array([[n, a] for n, a in steps], dtype=np.float64)


def _input_delays(input_delay, n_runs: int) -> list[float] | None:
    """``input_delay`` as one non-negative delay per run, or ``None`` (no delay line)."""
    if input_delay is None:
        return None
    values = np.atleast_1d(np.asarray(input_delay, dtype=object))
    if values.ndim != 1 or values.size not in (1, n_runs):
        raise ShapeError(
            describe("input_delay", f"one delay or {n_runs} (one per case)", input_delay)
        )
    out = []
    for v in values:
        try:
            tau = float(v)
        except (TypeError, ValueError):
            raise ParameterTypeError(describe("input_delay", "a number of seconds", v)) from None
        if not (np.isfinite(tau) and tau >= 0.0):
            raise ValidationError(describe("input_delay", "a finite delay >= 0 [s]", v))
        out.append(tau)
    return out * n_runs if len(out) == 1 else out


def _validate_run(plant, controller, reference, t_final, h, record_every, divergence_bound):
    t_final = positive("t_final", t_final)
    h = float(controller.T_s) if h is None else positive("h", h)
    record_every = positive_int("record_every", record_every)
    divergence_bound = positive("divergence_bound", divergence_bound)
    check_steps("T_s", controller.T_s, h)
    n_sample = steps_per("T_s", controller.T_s, h)
    check_steps("t_final", t_final, h)
    n_steps = steps_per("t_final", t_final, h)
    _check_sizes(plant, controller, reference)
    return h, record_every, divergence_bound, n_sample, n_steps


def _trial(loop: CompiledLoop, case, a: tuple, h: float) -> None:
    """One plain-Python call of every user kernel at ``t = 0``, before anything compiles.

    Catches results of the wrong size (a return-form function's length, an in-place
    write past its output) and exceptions, as :class:`~l1coord.errors.KernelError`.
    """
    users = user_kernels(loop.kernels)
    if not users:
        return
    x, cs, p, pc, pr, y, u, ref = (np.array(v, dtype=np.float64) for v in a[:8])
    n = case[0].n_states
    # alias -> (arguments before the output, output, its name, whether all of it is written)
    calls = {
        "plant_g": ((0.0, x.copy(), p.copy()), y, f"y (n_outputs = {y.size})", True),
        "reference": ((0.0, pr.copy()), ref, f"out ({ref.size} reference values)", True),
        "ctrl_init": ((0.0, y, ref, pc.copy()), cs, f"cs ({cs.size} controller states)", False),
        "ctrl_sample": ((0.0, y, ref, pc.copy()), cs, f"cs ({cs.size} controller states)", False),
        "ctrl_control": ((0.0, y, ref, pc.copy(), cs), u, f"u (n_inputs = {u.size})", False),
        "ctrl_advance": (
            (0.0, y, ref, u, pc.copy()),
            cs,
            f"cs ({cs.size} controller states)",
            False,
        ),
        "plant_f": ((0.0, x.copy(), u.copy(), p.copy()), np.zeros(n), f"dx (n_states = {n})", True),
        "plant_exact": (
            (0.0, x.copy(), u.copy(), p.copy(), h),
            np.zeros(n),
            f"xnew (n_states = {n})",
            True,
        ),
    }
    for alias, (args, out, out_name, fill) in calls.items():
        if alias in users:
            trial_call(users[alias], args, out, out_name=out_name, must_fill=fill)


def _warm(loop: CompiledLoop, case, call) -> None:
    """Compile (or load from the cache) by a zero-step call, turning Numba errors into ours."""
    with first_call(loop.module):
        warm_up(call, loop.kernels, _signatures(*case), what="the compiled loop")


def _guarded(loop: CompiledLoop, call, t_a: float, t_b: float):
    """``call()``, an exception of the compiled loop becoming a KernelError naming the kernel."""
    try:
        return call()
    except Exception as exc:
        raise runtime_error(loop.kernels, exc, f"between t = {t_a:.6g} and {t_b:.6g} s") from exc


def _result(
    ws: _Workspace,
    r: int,
    case,
    *,
    h,
    method,
    record_every,
    divergence_bound,
    status_code: int,
    timing: dict,
    throw: bool,
    input_delay: float | None = None,
) -> SimulationResult:
    plant, controller, _ = case
    T, X, Y, U, R, CS = (a[r] for a in (ws.T, ws.X, ws.Y, ws.U, ws.R, ws.CS))
    status, message = Status.SUCCESS, ""
    if status_code != 0:
        k_fail, i_fail = int(ws.info[r, 0]), int(ws.info[r, 1])
        t_fail = k_fail * h
        status = Status.DIVERGED
        message = (
            f"simulation diverged at t = {t_fail:.6g} s (step {k_fail}): plant state "
            f"x[{i_fail}] = {float(ws.x[r, i_fail]):.6g} exceeds the bound "
            f"{divergence_bound:g}"
        )
        keep = (k_fail - 1) // record_every + 1
        T, X, Y, U, R, CS = (a[:keep] for a in (T, X, Y, U, R, CS))
        if throw:
            raise SimulationError(message, time=t_fail, index=i_fail)
    signals = {"x": X, "y": Y, "u": U, "r": R}
    dims = {"x": ("state",), "y": ("output",), "u": ("input",), "r": ("reference",)}
    for name, (a, b, dim) in controller.state_layout().items():
        signals[name] = CS[:, a:b]
        dims[name] = (dim,)
    attrs = {
        "h": h,
        "T_s": float(controller.T_s),
        "method": method,
        "record_every": record_every,
        "plant": getattr(plant, "name", type(plant).__name__),
        "controller": type(controller).__name__,
        "jit": not jit_disabled(),
        "versions": versions(),
        "timing": dict(timing),
    }
    if input_delay is not None:
        attrs["input_delay"] = float(input_delay)
    return SimulationResult(
        time=T, signals=signals, dims=dims, status=status, message=message, attrs=attrs
    )


def simulate(
    plant,
    controller,
    reference,
    *,
    t_final: float,
    h: float | None = None,
    method: str = "rk4",
    record_every: int = 1,
    divergence_bound: float = 1e6,
    throw: bool = True,
    progress=None,
    input_delay: float | None = None,
    max_memory: int | str | None = None,
) -> SimulationResult:
    """Simulate one closed loop with fixed steps and periodic adaptation.

    Parameters
    ----------
    plant : AbstractPlant
        E.g. :class:`l1coord.models.Ch2MimoPlant` or a user's :class:`l1coord.models.Plant`.
    controller
        E.g. :class:`l1coord.l1.L1OutputFeedback`; it provides the kernels
        ``init/sample/control/advance`` and ``pack(h)``.
    reference : AbstractReference
        The reference ``r(t)``.
    t_final : float
        Horizon [s]; must be a whole number of steps ``h``.
    h : float, optional
        Integration step [s]; the controller's ``T_s`` by default.  ``T_s``
        must be an integer multiple of ``h``.
    method : {"rk4", "euler", "exact"}
        Plant stepper.
    record_every : int
        Keep every n-th step (memory grows with ``t_final / (h record_every)``).
    divergence_bound : float
        A plant state that is not finite or exceeds this magnitude stops the
        run with status ``DIVERGED``.
    throw : bool
        Raise :class:`l1coord.errors.SimulationError` on divergence (default);
        with ``False`` return the partial result with its status and message.
    progress : callable, optional
        Called as ``progress(done, total)`` with the steps done out of ``total``
        after each chunk of steps (chunks of about 0.2 s of wall time).  ``None``
        (default): silent.
    input_delay : float, optional
        Delay ``tau >= 0`` [s] between controller output and plant input (every
        input channel).  ``None`` (default) builds the loop without the delay
        line; ``0.0`` builds it and reproduces that loop bit for bit.  A delay
        that is not a whole number of steps ``h`` is interpolated linearly
        between held outputs (:mod:`l1coord.sim.templates`).  The recorded ``u``
        is the controller's output, before the delay.
    max_memory : int or str, optional
        Budget for the recorded signals, in bytes or as ``"8G"``; a run that
        would record more is refused before allocating (default: half the
        available memory; see ``l1coord._budget``).

    Returns
    -------
    SimulationResult
        Signals ``x, y, u, r`` and the controller's (``yhat``, ``sigma_hat``,
        ``y_des``, ...); ``attrs["timing"]`` has ``compile_s`` and ``simulate_s``.
    """
    h, record_every, divergence_bound, n_sample, n_steps = _validate_run(
        plant, controller, reference, t_final, h, record_every, divergence_bound
    )
    progress = progress_callback("progress", progress)
    case = (plant, controller, reference)
    _check_size(case, 1, n_steps, record_every, max_memory)
    taus = _input_delays(input_delay, 1)
    t0 = _time.perf_counter()
    loop = build_loop(plant, controller, reference, method=method, delay=taus is not None)
    mod = loop.module
    ws = _workspace([case], h, method, n_steps, record_every)
    if taus is not None:
        _delay_line(ws, taus, h, plant.n_inputs)
    a = ws.run_args(0)
    fixed = (h, n_sample, record_every, divergence_bound)
    _trial(loop, case, a, h)
    _warm(
        loop,
        case,
        lambda: (mod.initialise(h, *a[:6], a[7]), mod.run_chunk(0, 0, n_steps, *fixed, *a)),
    )
    compile_s = _time.perf_counter() - t0

    t1 = _time.perf_counter()
    status_code = 0
    for k0, k1 in chunks(n_steps + 1):
        status_code = _guarded(
            loop,
            lambda k0=k0, k1=k1: mod.run_chunk(k0, k1, n_steps, *fixed, *a),
            k0 * h,
            min(k1, n_steps) * h,
        )
        if status_code != 0:
            break
        if progress is not None:
            progress(min(k1, n_steps), n_steps)
    timing = {"compile_s": compile_s, "simulate_s": _time.perf_counter() - t1}
    return _result(
        ws,
        0,
        case,
        h=h,
        method=method,
        record_every=record_every,
        divergence_bound=divergence_bound,
        status_code=status_code,
        timing=timing,
        throw=throw,
        input_delay=None if taus is None else taus[0],
    )


def simulate_batch(
    cases,
    *,
    t_final: float,
    h: float | None = None,
    method: str = "rk4",
    record_every: int = 1,
    divergence_bound: float = 1e6,
    threads: int | None = None,
    input_delay=None,
    max_memory: int | str | None = None,
) -> list[SimulationResult]:
    """Simulate independent runs of one loop structure in one compiled, parallel loop.

    Parameters
    ----------
    cases : sequence of (plant, controller, reference)
        Runs that share their loop structure: the same plant, controller and
        reference types and sizes, differing only in parameter values, initial
        states and references (e.g. Monte Carlo draws).  Every case must give
        the same ``T_s``.
    t_final, h, method, record_every, divergence_bound
        As in :func:`simulate`, shared by every run.
    threads : int, optional
        Numba threads for this call (default: Numba's current setting).
    input_delay : float or sequence of float, optional
        Input delay [s], one for every run or one per case (as in :func:`simulate`).
    max_memory : int or str, optional
        Budget for the recorded signals of all runs together (see :func:`simulate`).

    Returns
    -------
    list of SimulationResult
        One per case, in order; a run that diverges has status ``DIVERGED``
        and does not stop the others (results are never raised).
    """
    cases = [tuple(c) for c in cases]
    if not cases or any(len(c) != 3 for c in cases):
        raise ParameterTypeError(
            describe("cases", "a non-empty sequence of (plant, controller, reference)", cases)
        )
    first = cases[0]
    h, record_every, divergence_bound, n_sample, n_steps = _validate_run(
        *first, t_final, h, record_every, divergence_bound
    )
    _check_size(first, len(cases), n_steps, record_every, max_memory)
    taus = _input_delays(input_delay, len(cases))
    delay = taus is not None
    t0 = _time.perf_counter()
    loop = build_loop(*first, method=method, delay=delay)
    for i, c in enumerate(cases[1:], start=1):
        _check_sizes(*c)
        if float(c[1].T_s) != float(first[1].T_s):
            raise ValidationError(
                describe(f"cases[{i}]", f"T_s = {first[1].T_s} (as case 0)", c[1].T_s)
            )
        if build_loop(*c, method=method, delay=delay).module is not loop.module:
            raise ValidationError(
                describe(
                    f"cases[{i}]",
                    "the loop structure of case 0 "
                    "(same model, controller and reference kinds and "
                    "sizes)",
                    f"{type(c[0]).__name__}, {type(c[1]).__name__}, {type(c[2]).__name__}",
                )
            )
    mod = loop.module
    ws = _workspace(cases, h, method, n_steps, record_every)
    if delay:
        _delay_line(ws, taus, h, first[0].n_inputs)
    a = ws.run_args(None)
    fixed = (h, n_sample, record_every, divergence_bound)
    _trial(loop, first, ws.run_args(0), h)

    import numba

    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(positive_int("threads", threads))
    try:
        _warm(
            loop,
            first,
            lambda: (
                mod.initialise_batch(h, *a[:6], a[7]),
                mod.run_batch(0, 0, n_steps, *fixed, *a),
            ),
        )
        compile_s = _time.perf_counter() - t0
        t1 = _time.perf_counter()
        for k0, k1 in chunks(n_steps + 1, first=max(16, 2000 // len(cases))):
            # chunks: Ctrl-C is seen between them
            _guarded(
                loop,
                lambda k0=k0, k1=k1: mod.run_batch(k0, k1, n_steps, *fixed, *a),
                k0 * h,
                min(k1, n_steps) * h,
            )
        simulate_s = _time.perf_counter() - t1
    finally:
        numba.set_num_threads(previous)
    timing = {"compile_s": compile_s, "simulate_s": simulate_s, "batch_size": len(cases)}
    return [
        _result(
            ws,
            r,
            c,
            h=h,
            method=method,
            record_every=record_every,
            divergence_bound=divergence_bound,
            status_code=int(ws.info[r, 2]),
            timing=timing,
            throw=False,
            input_delay=None if taus is None else taus[r],
        )
        for r, c in enumerate(cases)
    ]
