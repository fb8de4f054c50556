"""Compile an exported controller with the system C compiler and replay a simulation.

:func:`replay` builds the exported source as a shared library together with a
small driver that calls ``<prefix>_init`` once and ``<prefix>_step`` once per
step over recorded measurements and references, loads it with ``ctypes``
and returns the control sequence of the C code.  Fed with the measurements
``y`` and references ``r`` of an :func:`l1coord.sim.simulate` run (recorded at
every step), the exported controller must return the run's control ``u``:
:func:`deviation` measures how far it is.  The test suite runs this check for
every exportable controller, so the exported code and the engine cannot drift
apart.
"""

from __future__ import annotations

import ctypes
import os
import pathlib
import shutil
import subprocess
import tempfile

import numpy as np

from ..errors import CompilationError, OptionalDependencyError, ShapeError, describe
from .c import CExport

__all__ = [
    "CFLAGS",
    "c_compiler",
    "compile_shared",
    "replay",
    "closed_loop",
    "deviation",
    "driver_source",
]

#: The warning flags the exported code compiles cleanly under.
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


def c_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the ``PATH``.

    Raises
    ------
    OptionalDependencyError
        When none is installed.
    """
    cand = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in cand:
        path = shutil.which(name)
        if path:
            return path
    raise OptionalDependencyError(
        "compiling the exported C code needs a C compiler (cc, gcc or clang; or set CC); "
        "on Debian or Ubuntu: apt-get install gcc libc6-dev"
    )


def driver_source(export: CExport) -> str:
    """C source of ``<prefix>_replay(n, Y, ny, R, nr, U)``: init on the first row, then
    one step per row of the row-major ``Y`` (``n x ny``) and ``R`` (``n x nr``)."""
    p = export.prefix
    real = f"{p}_real"
    return "\n".join(
        [
            f'#include "{p}.h"',
            "",
            f"void {p}_replay(long n, const {real} *Y, long ny, const {real} *R, long nr,",
            f"                {real} *U);",
            "",
            f"void {p}_replay(long n, const {real} *Y, long ny, const {real} *R, long nr,",
            f"                {real} *U)",
            "{",
            f"    {p}_state s;",
            "    long k;",
            "    if (n <= 0) {",
            "        return;",
            "    }",
            f"    {p}_init(&s, Y, R);",
            "    for (k = 0; k < n; ++k) {",
            f"        {p}_step(&s, Y + k * ny, R + k * nr, U + k * {p.upper()}_NUM_U);",
            "    }",
            "}",
            "",
            f"long {p}_state_bytes(void);",
            "",
            f"long {p}_state_bytes(void)",
            "{",
            f"    return (long)sizeof({p}_state);",
            "}",
            "",
        ]
    )


def compile_shared(
    export: CExport,
    directory: str | os.PathLike,
    *,
    extra_sources: dict[str, str] | None = None,
    optimise: str = "-O2",
) -> pathlib.Path:
    """Write the export (and ``extra_sources``: name -> text) into ``directory`` and build
    ``lib<prefix>-<random>.so`` with :data:`CFLAGS` plus ``-shared -fPIC``.

    Raises
    ------
    CompilationError
        When the compiler reports an error or a warning (``-Werror``).
    """
    d = pathlib.Path(directory)
    export.write(d)
    sources = [d / f"{export.prefix}.c"]
    for name, text in (extra_sources or {}).items():
        (d / name).write_text(text)
        sources.append(d / name)
    # a new name per build: the dynamic loader keeps a loaded path's first library
    lib = d / f"lib{export.prefix}-{os.urandom(6).hex()}.so"
    cmd = [c_compiler(), *CFLAGS, optimise, "-shared", "-fPIC", *map(str, sources), "-o", str(lib)]
    cmd.append("-lm")
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CompilationError(
            f"the exported C code did not compile cleanly ({' '.join(cmd)}):\n{proc.stderr}"
        )
    return lib


def replay(
    export: CExport,
    y: np.ndarray,
    ref: np.ndarray,
    *,
    directory: str | os.PathLike | None = None,
) -> np.ndarray:
    """The control sequence of the compiled export fed with ``y`` and ``ref``, one row a step.

    Parameters
    ----------
    export : CExport
    y : (n, >= n_y) array_like
        Measurements, one row per step (extra columns are passed and not read).
    ref : (n, n_ref) array_like
        References.
    directory : path, optional
        Where to build; a temporary directory (removed afterwards) by default.

    Returns
    -------
    (n, n_u) ndarray
        ``u`` of every step, as float64.
    """
    dtype = np.float64 if export.precision == "double" else np.float32
    Y = np.ascontiguousarray(np.atleast_2d(np.asarray(y, dtype=np.float64)), dtype=dtype)
    R = np.ascontiguousarray(np.atleast_2d(np.asarray(ref, dtype=np.float64)), dtype=dtype)
    if Y.shape[1] < export.n_y:
        raise ShapeError(describe("y", f"rows of at least {export.n_y} values", Y.shape))
    if R.shape[1] != export.n_ref or R.shape[0] != Y.shape[0]:
        raise ShapeError(describe("ref", f"shape ({Y.shape[0]}, {export.n_ref})", R.shape))
    n = Y.shape[0]
    out = np.zeros((n, export.n_u), dtype=dtype)
    with tempfile.TemporaryDirectory() if directory is None else _keep(directory) as d:
        lib_path = compile_shared(
            export, d, extra_sources={f"{export.prefix}_replay.c": driver_source(export)}
        )
        lib = ctypes.CDLL(str(lib_path))
        fn = getattr(lib, f"{export.prefix}_replay")
        ptr = ctypes.c_void_p
        fn.argtypes = [ctypes.c_long, ptr, ctypes.c_long, ptr, ctypes.c_long, ptr]
        fn.restype = None
        fn(n, Y.ctypes.data, Y.shape[1], R.ctypes.data, R.shape[1], out.ctypes.data)
    return out.astype(np.float64)


class _keep:
    def __init__(self, path):
        self.path = pathlib.Path(path)

    def __enter__(self):
        self.path.mkdir(parents=True, exist_ok=True)
        return self.path

    def __exit__(self, *exc):
        return False


def deviation(u: np.ndarray, u_ref: np.ndarray) -> float:
    """``max |u - u_ref| / max |u_ref|`` over the whole sequence (NaN for a NaN anywhere).

    Raises
    ------
    ShapeError
        When the shapes differ.
    """
    u = np.asarray(u, dtype=np.float64)
    u_ref = np.asarray(u_ref, dtype=np.float64)
    if u.shape != u_ref.shape:
        raise ShapeError(describe("u", f"shape {u_ref.shape}", u.shape))
    scale = float(np.max(np.abs(u_ref))) if u_ref.size else 0.0
    diff = float(np.max(np.abs(u - u_ref))) if u.size else 0.0
    if not (np.isfinite(diff) and np.isfinite(scale)):
        return float("nan")
    if scale == 0.0:
        return 0.0 if diff == 0.0 else float("inf")
    return diff / scale


def _kernel_function(kern, name: str):
    """A kernel as a Numba function of the library's in-place form."""
    from numba import njit

    inner = njit(kern.python_function())
    if kern.source is not None or kern.returns is None:
        return inner
    if kern.returns == 4:

        @njit
        def adapted4(a, b, c, d, out):
            res = inner(a, b, c, d)
            for i in range(out.shape[0]):
                out[i] = res[i]

        return adapted4

    @njit
    def adapted3(a, b, c, out):
        res = inner(a, b, c)
        for i in range(out.shape[0]):
            out[i] = res[i]

    return adapted3


def closed_loop(
    export: CExport,
    plant,
    reference,
    *,
    t_final: float,
    method: str = "rk4",
    directory: str | os.PathLike | None = None,
) -> dict[str, np.ndarray]:
    """Run the compiled export in closed loop with ``plant``, integrated as the engine does.

    The plant is stepped by the engine's own stepper source
    (:func:`l1coord.sim.steppers.stepper_source`) over the plant's kernels, in a
    Numba loop of the engine's order (:mod:`l1coord.sim.templates`): output,
    reference, ``<prefix>_step`` (called through ``ctypes``), record, plant step.

    Parameters
    ----------
    export : CExport
    plant : AbstractPlant
    reference : AbstractReference
    t_final : float
        Horizon [s], a whole number of steps ``export.h``.
    method : {"rk4", "euler"}
        Plant stepper.

    Returns
    -------
    dict
        ``"u"``, ``"y"``, ``"x"``: one row per step ``k = 0 .. t_final / h``, like a
        result of :func:`l1coord.sim.simulate` recorded at every step.
    """
    from numba import njit

    from .._validate import steps_per
    from ..errors import ValidationError
    from ..sim.steppers import stepper_source

    if method not in ("rk4", "euler"):
        raise ValidationError(describe("method", "'rk4' or 'euler'", method))
    n_total = steps_per("t_final", t_final, export.h)
    h = export.h
    nx = plant.n_states
    f = _kernel_function(plant.derivative_kernel(), "f")
    g = _kernel_function(plant.output_kernel(), "g")
    r = _kernel_function(reference.kernel(), "r")
    ns = {"plant_f": f}
    exec(stepper_source(method, "plant_step", "plant_f", nx), ns)  # noqa: S102 - library source
    plant_step = njit(ns["plant_step"])
    dtype = np.float64 if export.precision == "double" else np.float32
    n_y = int(plant.n_outputs)
    n_r = int(reference.size)
    n_u = export.n_u
    if n_y < export.n_y:
        raise ShapeError(describe("plant", f"at least {export.n_y} outputs", n_y))
    if n_r != export.n_ref:
        raise ShapeError(describe("reference", f"{export.n_ref} channels", n_r))
    with tempfile.TemporaryDirectory() if directory is None else _keep(directory) as d:
        lib_path = compile_shared(
            export, d, extra_sources={f"{export.prefix}_replay.c": driver_source(export)}
        )
        lib = ctypes.CDLL(str(lib_path))
        ptr = ctypes.c_void_p
        init = getattr(lib, f"{export.prefix}_init")
        init.argtypes = [ptr, ptr, ptr]
        init.restype = None
        step = getattr(lib, f"{export.prefix}_step")
        step.argtypes = [ptr, ptr, ptr, ptr]
        step.restype = None
        nbytes = getattr(lib, f"{export.prefix}_state_bytes")
        nbytes.restype = ctypes.c_long
        state = np.zeros(int(nbytes()) // 8 + 1, dtype=np.float64)

        @njit
        def loop(x, p, pr, state, yc, rc, uc, U, Y, X):
            nxl = x.shape[0]
            d1 = np.empty(nxl)
            d2 = np.empty(nxl)
            d3 = np.empty(nxl)
            d4 = np.empty(nxl)
            xt = np.empty(nxl)
            y = np.empty(Y.shape[1])
            ref = np.empty(rc.shape[0])
            u = np.empty(U.shape[1])
            g(0.0, x, p, y)
            r(0.0, pr, ref)
            for i in range(yc.shape[0]):
                yc[i] = y[i]
            for i in range(rc.shape[0]):
                rc[i] = ref[i]
            init(state.ctypes, yc.ctypes, rc.ctypes)
            for k in range(U.shape[0]):
                t = k * h
                g(t, x, p, y)
                r(t, pr, ref)
                for i in range(yc.shape[0]):
                    yc[i] = y[i]
                for i in range(rc.shape[0]):
                    rc[i] = ref[i]
                step(state.ctypes, yc.ctypes, rc.ctypes, uc.ctypes)
                for i in range(u.shape[0]):
                    u[i] = uc[i]
                    U[k, i] = u[i]
                for i in range(y.shape[0]):
                    Y[k, i] = y[i]
                for i in range(nxl):
                    X[k, i] = x[i]
                plant_step(t, x, u, p, h, d1, d2, d3, d4, xt)

        x = np.array(plant.x0, dtype=np.float64)
        U = np.zeros((n_total + 1, n_u))
        Y = np.zeros((n_total + 1, n_y))
        X = np.zeros((n_total + 1, nx))
        loop(
            x,
            np.asarray(plant.params, dtype=np.float64),
            np.asarray(reference.pack(), dtype=np.float64),
            state,
            np.zeros(max(n_y, export.n_y), dtype=dtype),
            np.zeros(n_r, dtype=dtype),
            np.zeros(n_u, dtype=dtype),
            U,
            Y,
            X,
        )
    return {"u": U, "y": Y, "x": X}
