"""The fixed-step hybrid simulation engine.

:func:`simulate` runs one closed loop -- a plant, a controller and a
reference -- as one compiled loop (see :mod:`l1coord.sim.codegen` and
docs/kernels.md for the kernel interface and the hybrid timing):

* continuous plant states by RK4 (``method="rk4"``, default) or Euler with a
  fixed step ``h``, the control held over each step; plants with an exact
  discretisation (:class:`l1coord.models.LinearPlant`) also take ``"exact"``;
* the controller's linear parts stepped exactly (zero-order hold);
* the controller's discrete update (the piecewise-constant adaptive law) every
  ``T_s``, which must be an integer multiple of ``h``.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from .._validate import positive, positive_int, steps_per
from ..errors import (CompilationError, ParameterTypeError, ShapeError, SimulationError,
                      ValidationError, describe)
from .codegen import Kernel, compile_loop, diagnose, jit_disabled, numba_reason
from .result import SimulationResult, Status, versions
from .templates import STEPPERS, single_loop_source

__all__ = ["simulate", "build_loop", "CompiledLoop", "METHODS"]

METHODS = tuple(STEPPERS)


@dataclass(frozen=True)
class CompiledLoop:
    """The generated module of one closed-loop structure (plant, controller, reference, stepper)."""

    module: ModuleType
    kernels: dict
    method: str


def _loop_kernels(plant, controller, reference, method: str) -> dict[str, Kernel]:
    kernels = {"plant_f": plant.derivative_kernel(), "plant_g": plant.output_kernel(),
               "reference": reference.kernel()}
    kernels.update(controller.kernels())
    if method == "exact":
        ex = plant.exact_step_kernel()
        if ex is None:
            raise ValidationError(describe("method", f"one of 'rk4', 'euler' (plant "
                                           f"{type(plant).__name__} has no exact stepper)",
                                           method))
        kernels["plant_exact"] = ex
    return kernels


def build_loop(plant, controller, reference, *, method: str = "rk4") -> CompiledLoop:
    """Generate (or fetch from the cache) the compiled loop of one closed-loop structure."""
    if method not in STEPPERS:
        raise ValidationError(describe("method", f"one of {list(STEPPERS)}", method))
    kernels = _loop_kernels(plant, controller, reference, method)
    name = f"{type(plant).__name__}_{type(controller).__name__}_{method}".lower()
    module = compile_loop(single_loop_source(method, plant.n_states), kernels, name=name)
    return CompiledLoop(module=module, kernels=kernels, method=method)


def _check_sizes(plant, controller, reference) -> None:
    for attr in ("n_states", "n_inputs", "n_outputs", "params", "x0"):
        if not hasattr(plant, attr):
            raise ParameterTypeError(describe("plant", f"a plant with attribute {attr!r}",
                                              type(plant).__name__))
    if plant.n_inputs != controller.n_inputs:
        raise ShapeError(describe("controller", f"{plant.n_inputs} control inputs (as the "
                                  "plant)", controller.n_inputs))
    if plant.n_outputs != controller.n_outputs:
        raise ShapeError(describe("controller", f"{plant.n_outputs} measured outputs (as the "
                                  "plant)", controller.n_outputs))
    if reference.size != controller.n_ref:
        raise ShapeError(describe("reference", f"{controller.n_ref} channels",
                                  reference.size))
    if not np.all(np.isfinite(plant.x0)):
        raise ValidationError(describe("plant.x0", "finite initial states", plant.x0))


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _signatures(plant, controller, reference) -> dict:
    from numba import float64, types

    v = float64[::1]
    return {"plant_f": (float64, v, v, v, v), "plant_g": (float64, v, v, v),
            "reference": (float64, v, v)}


def simulate(plant, controller, reference, *, t_final: float, h: float | None = None,
             method: str = "rk4", record_every: int = 1, divergence_bound: float = 1e6,
             throw: bool = True, progress: bool = False) -> SimulationResult:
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
    progress : bool
        Show a progress bar when the run takes more than about two seconds.

    Returns
    -------
    SimulationResult
        Signals ``x, y, u, r`` and the controller's (``yhat``, ``sigma_hat``,
        ``y_des``, ...); ``attrs["timing"]`` has ``compile_s`` and ``simulate_s``.
    """
    t_final = positive("t_final", t_final)
    h = float(controller.T_s) if h is None else positive("h", h)
    record_every = positive_int("record_every", record_every)
    divergence_bound = positive("divergence_bound", divergence_bound)
    n_sample = steps_per("T_s", controller.T_s, h)
    n_steps = steps_per("t_final", t_final, h)
    _check_sizes(plant, controller, reference)

    t0 = _time.perf_counter()
    loop = build_loop(plant, controller, reference, method=method)
    mod = loop.module
    n, m_u, m_y = plant.n_states, plant.n_inputs, plant.n_outputs
    p = _f64(plant.exact_step_params(h) if method == "exact" else plant.params)
    pc = _f64(controller.pack(h))
    pr = _f64(reference.pack())
    x = _f64(plant.x0).copy()
    cs = np.zeros(controller.n_state)
    y = np.zeros(m_y)
    u = np.zeros(m_u)
    ref = np.zeros(reference.size)
    n_rec = n_steps // record_every + 1
    T = np.full(n_rec, np.nan)
    X = np.full((n_rec, n), np.nan)
    Y = np.full((n_rec, m_y), np.nan)
    U = np.full((n_rec, m_u), np.nan)
    R = np.full((n_rec, reference.size), np.nan)
    CS = np.full((n_rec, controller.n_state), np.nan)
    info = np.zeros(2, dtype=np.int64)
    args = (h, n_sample, record_every, divergence_bound, x, cs, p, pc, pr, y, u, ref,
            T, X, Y, U, R, CS, info)
    try:
        mod.initialise(h, x, cs, p, pc, pr, y, ref)
        mod.run_chunk(0, 0, n_steps, *args)  # compile or load from cache
    except CompilationError:
        raise
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):
            why = diagnose(loop.kernels, _signatures(plant, controller, reference))
            raise CompilationError(why or f"the compiled loop could not be built: "
                                   f"{numba_reason(exc)}") from None
        raise
    compile_s = _time.perf_counter() - t0

    t1 = _time.perf_counter()
    status_code = 0
    n_chunks = 1 if n_steps < 20_000 else 50
    bounds = np.linspace(0, n_steps + 1, n_chunks + 1).astype(np.int64)
    bar = None
    for c in range(n_chunks):
        status_code = mod.run_chunk(int(bounds[c]), int(bounds[c + 1]), n_steps, *args)
        if status_code != 0:
            break
        if progress and bar is None and c == 0 and n_chunks > 1:
            elapsed = _time.perf_counter() - t1
            if elapsed * n_chunks > 2.0:
                from tqdm import tqdm

                bar = tqdm(total=n_chunks, initial=1, desc="simulate", unit="chunk",
                           leave=False)
        elif bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    simulate_s = _time.perf_counter() - t1

    status, message = Status.SUCCESS, ""
    if status_code != 0:
        k_fail, i_fail = int(info[0]), int(info[1])
        t_fail = k_fail * h
        status = Status.DIVERGED
        message = (f"simulation diverged at t = {t_fail:.6g} s (step {k_fail}): plant state "
                   f"x[{i_fail}] = {x[i_fail]!r} exceeds the bound {divergence_bound:g}")
        keep = (k_fail - 1) // record_every + 1
        T, X, Y, U, R, CS = (a[:keep] for a in (T, X, Y, U, R, CS))
        if throw:
            raise SimulationError(message, time=t_fail, index=i_fail)

    signals = {"x": X, "y": Y, "u": U, "r": R}
    dims = {"x": ("state",), "y": ("output",), "u": ("input",), "r": ("output",)}
    for name, (a, b, dim) in controller.state_layout().items():
        signals[name] = CS[:, a:b]
        dims[name] = (dim,)
    attrs = {"h": h, "T_s": float(controller.T_s), "method": method,
             "record_every": record_every, "plant": getattr(plant, "name", type(plant).__name__),
             "controller": type(controller).__name__, "jit": not jit_disabled(),
             "versions": versions(),
             "timing": {"compile_s": compile_s, "simulate_s": simulate_s}}
    return SimulationResult(time=T, signals=signals, dims=dims, status=status,
                            message=message, attrs=attrs)
