"""Export of a designed controller as C99 source (:func:`to_c`).

The exporter reads a controller the way the compiled engine runs it: its
:class:`~l1coord.sim.layout.BoundLayout` (the names, shapes and offsets of the
parameter array ``pc`` and the state array ``cs``), its packed parameters
``pack(h)`` (the zero-order-hold matrices, the adaptation gain
``Phi(T_s)^-1 e^(A_m T_s)``, the discretised filter, all computed by the
library) and its four kernels, which the private translator of this package
translates into C operation by operation.  ``step`` calls the kernels in the
order of the engine's loop (:mod:`l1coord.sim.templates`):

1. every ``T_s / h``-th call, starting with the first: the adaptive law (``sample``);
2. the control law writes ``u`` (``control``);
3. the controller state advances over ``[t, t + h]`` with ``u`` held (``advance``).

So what is exported is what is simulated: in double precision, with
floating-point contraction off (ISO C mode), the exported ``step`` returns the
simulation's control sequence bit for bit when fed the same measurements.
"""

from __future__ import annotations

import os
import pathlib
import re
from dataclasses import dataclass, field, fields

import numpy as np

from .. import __version__
from ..errors import OutputError, ParameterTypeError, ValidationError, describe
from ..sim._depkey import is_library_function
from ..sim.codegen import _py_func
from ._translate import ARRAY, REAL, ArrayArg, CTranslator

__all__ = ["CExport", "to_c", "SUPPORTED", "PRECISIONS"]

PRECISIONS = ("double", "float")

#: Names of the controller classes the exporter accepts (import paths).
SUPPORTED = (
    "l1coord.l1.L1OutputFeedback",
    "l1coord.l1.L1StateFeedback",
    "l1coord.l1.L1ProjectionStateFeedback",
    "l1coord.framework.L1Tracker",
)

_KERNELS = ("ctrl_init", "ctrl_sample", "ctrl_control", "ctrl_advance")


@dataclass(frozen=True)
class CExport:
    """The exported files of one controller (text, by file name).

    Attributes
    ----------
    prefix : str
        Prefix of every exported C name (``<prefix>_step``, ``<prefix>_state``).
    files : dict of str to str
        ``<prefix>.h``, ``<prefix>.c`` and ``example_main.c``.
    h, T_s : float
        Step and adaptation period of the exported design [s].
    precision : str
        ``"double"`` or ``"float"``.
    n_y, n_ref, n_u, n_state : int
        Sizes of the measurement read, the reference, the control and the state.
    """

    prefix: str
    files: dict
    h: float
    T_s: float
    precision: str
    n_y: int
    n_ref: int
    n_u: int
    n_state: int
    sample_steps: int
    state_offsets: dict = field(default_factory=dict)

    @property
    def header(self) -> str:
        """Text of ``<prefix>.h``."""
        return self.files[f"{self.prefix}.h"]

    @property
    def source(self) -> str:
        """Text of ``<prefix>.c``."""
        return self.files[f"{self.prefix}.c"]

    @property
    def example(self) -> str:
        """Text of ``example_main.c``."""
        return self.files["example_main.c"]

    def write(self, out: str | os.PathLike) -> dict[str, pathlib.Path]:
        """Write the files into the directory ``out`` (created if missing).

        Raises
        ------
        OutputError
            When the directory or a file cannot be written.
        """
        out = pathlib.Path(out)
        try:
            out.mkdir(parents=True, exist_ok=True)
            paths = {}
            for name, text in self.files.items():
                path = out / name
                path.write_text(text)
                paths[name] = path
        except OSError as exc:
            raise OutputError(
                f"cannot write the exported C files into {str(out)!r}: {exc}"
            ) from None
        return paths


# ------------------------------------------------------------------ the controller
def _resolve_controller(controller, agent):
    """The engine controller of ``controller`` and a label of its kind."""
    from ..framework import L1Tracker
    from ..l1 import L1OutputFeedback, L1ProjectionStateFeedback, L1StateFeedback

    if isinstance(controller, L1Tracker):
        if agent is None:
            raise ParameterTypeError(
                describe(
                    "agent",
                    "the agent model whose tracker to export (an L1Tracker builds one "
                    "controller per agent from its nominal input matrix)",
                    None,
                )
            )
        return controller.controller_for(agent), (
            f"L1Tracker (chapter-5 framework) of the agent {agent!r}; "
            "ref = [y*, y*'] (tracking reference and its derivative)"
        )
    if agent is not None:
        raise ParameterTypeError(
            describe("agent", "None for a controller that is not an L1Tracker", agent)
        )
    kinds = {
        L1OutputFeedback: "L1OutputFeedback (chapter 2)",
        L1StateFeedback: "L1StateFeedback (piecewise-constant law)",
        L1ProjectionStateFeedback: "L1ProjectionStateFeedback (projection law)",
    }
    for cls, label in kinds.items():
        if isinstance(controller, cls):
            return controller, label
    raise ParameterTypeError(
        describe(
            "controller",
            f"one of {', '.join(s.rsplit('.', 1)[1] for s in SUPPORTED)}",
            type(controller).__name__,
            hint="only the library's L1 controllers, whose kernels the exporter "
            "translates, can be exported",
        )
    )


def _check_kernels(kernels: dict) -> None:
    """Refuse a controller whose kernels are not the library's own functions."""
    missing = [k for k in _KERNELS if k not in kernels]
    if missing:
        raise ValidationError(
            describe("controller", "the four controller kernels", f"missing {missing}")
        )
    for alias, kern in kernels.items():
        func = kern.func
        if func is None or not is_library_function(_py_func(func)):
            what = "generated source" if func is None else repr(_py_func(func).__name__)
            raise ValidationError(
                describe(
                    "controller",
                    "a controller running the library's own kernels",
                    f"kernel {alias!r} is {what}, a user's own function",
                    hint="the exporter proves equality only for the library's kernels; "
                    "export the library controller the design builds on",
                )
            )


def _check_finite(pc: np.ndarray, lay) -> None:
    bad = [
        name for name, _ in lay.layout.params if not np.all(np.isfinite(pc[lay.param_slice(name)]))
    ]
    if bad:
        raise ValidationError(
            describe(
                "controller",
                "finite matrices in every parameter block",
                f"non-finite values in {', '.join(map(repr, bad))}",
                hint="the design's discretisation overflowed; check its gains and the step h",
            )
        )


def _design_lines(ctrl, label: str, design: dict | None) -> list[str]:
    lines = [f"controller: {label}"]
    for f in fields(ctrl):
        if not f.init:
            continue
        val = getattr(ctrl, f.name)
        if val is None:
            continue
        lines.extend(_format_value(f.name, val))
    if design:
        lines.append("design source:")
        for k, v in design.items():
            lines.extend(_format_value(f"  {k}", v))
    return lines


def _format_value(name: str, val) -> list[str]:
    if isinstance(val, np.ndarray):
        rows = np.atleast_2d(val)
        text = "; ".join(" ".join(f"{x + 0.0:.17g}" for x in row) for row in rows)
        return [f"{name} = [{text}]"]
    if hasattr(val, "A") and hasattr(val, "B") and hasattr(val, "C"):  # a state space
        out = [f"{name}: state space"]
        for key in ("A", "B", "C", "D"):
            m = getattr(val, key, None)
            if m is not None:
                out.extend(_format_value(f"  {name}.{key}", np.asarray(m)))
        return out
    if hasattr(val, "system") and hasattr(val, "n_states"):  # a LowPassFilter
        return _format_value(name, val.system)
    if isinstance(val, float):
        return [f"{name} = {val!r}"]
    text = repr(val)
    return [f"{name} = {text}"]


# ------------------------------------------------------------------ emission
def _lit(v: float, precision: str) -> str:
    if precision == "float":
        v = float(np.float32(v))
    text = repr(float(v))
    if "." not in text and "e" not in text:
        text += ".0"
    return text + ("f" if precision == "float" else "")


def _comment(lines: list[str]) -> str:
    body = []
    for ln in lines:
        ln = ln.replace("*/", "* /")
        body.append((" * " + ln).rstrip())
    return "/*\n" + "\n".join(body) + "\n */"


def to_c(
    controller,
    h: float | None = None,
    *,
    precision: str = "double",
    prefix: str = "l1c",
    agent=None,
    design: dict | None = None,
    out: str | os.PathLike | None = None,
) -> CExport:
    """Export a designed controller as C99: a header, a source file and an example.

    Parameters
    ----------
    controller : L1OutputFeedback, L1StateFeedback, L1ProjectionStateFeedback or L1Tracker
        The design.  An :class:`~l1coord.framework.L1Tracker` needs ``agent``.
    h : float, optional
        The rate of ``step`` [s] (the integration step of the simulation); the
        controller's ``T_s`` by default, as in :func:`l1coord.sim.simulate`.
        ``T_s`` must be an integer multiple of ``h``.
    precision : {"double", "float"}
        The C type of every real value.  ``"double"`` reproduces the simulation
        bit for bit; ``"float"`` halves the memory for microcontrollers with a
        single-precision FPU (its deviation is measured in docs/export.md).
    prefix : str
        Prefix of the exported names and files (a C identifier).
    agent : AbstractAgent, optional
        For an ``L1Tracker``: the agent whose tracker is exported.
    design : dict, optional
        Where the design came from (scenario id, parameter values), written
        into the comment block.
    out : path, optional
        Also write the files into this directory.

    Returns
    -------
    CExport

    Raises
    ------
    ParameterTypeError
        For a controller of another type, or a bad ``prefix``/``agent``.
    ValidationError
        For a controller whose kernels are a user's own functions, a parameter
        block with a non-finite value, a bad ``precision`` or an ``h`` that does
        not divide ``T_s``.
    """
    if precision not in PRECISIONS:
        raise ValidationError(describe("precision", "'double' or 'float'", precision))
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,30}", prefix):
        raise ParameterTypeError(
            describe("prefix", "a C identifier of at most 31 characters", prefix)
        )
    ctrl, label = _resolve_controller(controller, agent)
    T_s = ctrl.T_s
    if T_s is None:
        raise ValidationError(describe("controller", "a controller with a sample period", None))
    h = float(T_s) if h is None else h
    n_sample = ctrl.sample_steps(h)
    h = float(h)
    kernels = ctrl.kernels()
    _check_kernels(kernels)
    lay = ctrl.layout()
    pc = np.asarray(ctrl.pack(h), dtype=np.float64)
    if pc.shape != (lay.n_params,):
        raise ValidationError(
            describe("controller", f"a parameter array of {lay.n_params} values", pc.shape)
        )
    _check_finite(pc, lay)

    P = prefix
    U = prefix.upper()
    real = precision
    consts = lay.constants
    names = {}
    for k in consts:
        if k.startswith("o_"):
            names[k] = f"{U}_O_{k[2:].upper()}"
        elif k.startswith("s_"):
            names[k] = f"{U}_S_{k[2:].upper()}"
        else:
            names[k] = f"{U}_SIZE_{k.upper()}"
    if len(set(names.values())) != len(names):
        raise ValidationError(
            describe("controller", "layout names that differ beyond letter case", sorted(consts))
        )
    n_y = int(ctrl.n_outputs)
    n_ref = int(ctrl.n_ref)
    n_u = int(ctrl.n_inputs)
    n_state = int(lay.n_state)
    lengths = {
        "y": f"{U}_NUM_Y",
        "ref": f"{U}_NUM_REF",
        "pc": f"{U}_NUM_PARAMS",
        "cs": f"{U}_NUM_STATE",
        "u": f"{U}_NUM_U",
    }

    def resolve(name, func):
        kern = kernels.get(name)
        if kern is None or name in _KERNELS:
            return None
        return kern.func

    tr = CTranslator(real, P, names, resolve)

    def arr(name, const):
        return (name, ARRAY, ArrayArg(lengths[name]), const)

    scal = ("t", REAL, None, False)
    specs = {
        "ctrl_init": [scal, arr("y", True), arr("ref", True), arr("pc", True), arr("cs", False)],
        "ctrl_sample": [scal, arr("y", True), arr("ref", True), arr("pc", True), arr("cs", False)],
        "ctrl_control": [
            scal,
            arr("y", True),
            arr("ref", True),
            arr("pc", True),
            arr("cs", False),
            arr("u", False),
        ],
        "ctrl_advance": [
            scal,
            arr("y", True),
            arr("ref", True),
            arr("u", True),
            arr("pc", True),
            arr("cs", False),
        ],
    }
    bodies = {}
    for alias in _KERNELS:
        kern = kernels[alias]
        bodies[alias] = tr.kernel(kern.func, f"{P}_{alias}", specs[alias], role=kern.role)
    helpers = tr.helper_definitions()
    int_helpers = tr.int_helpers()
    code = "\n".join([*helpers, *bodies.values()])
    uses_math = bool(re.search(r"\b(sqrtf?|expf?|sinf?|cosf?|tanhf?|fabsf?)\(", code))

    # ---- comment block
    info = [
        f"Generated by l1coord {__version__} (l1coord.export.to_c).",
        "Do not edit: re-export after a redesign (docs/export.md).",
        "",
        f"Rate: call {P}_step every h = {h!r} s ({1.0 / h:.6g} Hz); the adaptive law runs",
        f"inside it every T_s = {float(T_s)!r} s ({n_sample} step(s)), on the first call first.",
        f"Precision: {precision}.  Sizes: y {n_y} (read), ref {n_ref}, u {n_u}, state {n_state}.",
        "",
        "Design:",
        *[f"  {ln}" for ln in _design_lines(ctrl, label, design)],
        "",
        "Exported with the step h above: every matrix below was computed by l1coord for",
        "this h and T_s (zero-order-hold matrices, the adaptation gain, the filter's",
        "discretisation); the constants round-trip to the library's values"
        + (" (rounded to float)." if precision == "float" else "."),
    ]
    block = _comment(info)

    # ---- header
    state_doc = []
    state_defs = []
    for name, _shape, _dim, _label in lay.layout.state:
        sl = lay.state_slice(name)
        state_defs.append(f"#define {U}_S_{name.upper()} {sl.start}")
        state_defs.append(f"#define {U}_LEN_{name.upper()} {sl.stop - sl.start}")
        state_doc.append(name)
    size_defs = [f"#define {names[k]} {v}" for k, v in lay.sizes.items()]
    guard = f"{U}_H"
    header = "\n".join(
        [
            block,
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            "#ifdef __cplusplus",
            'extern "C" {',
            "#endif",
            "",
            "/* step [s], adaptation period [s] and steps per adaptation period */",
            f"#define {U}_H_STEP {h!r}",
            f"#define {U}_T_SAMPLE {float(T_s)!r}",
            f"#define {U}_SAMPLE_STEPS {n_sample}",
            "",
            "/* sizes: measurements read by step (y[0] .. y[NUM_Y - 1]), reference, control,",
            " * controller state, parameters */",
            f"#define {U}_NUM_Y {n_y}",
            f"#define {U}_NUM_REF {n_ref}",
            f"#define {U}_NUM_U {n_u}",
            f"#define {U}_NUM_STATE {n_state}",
            f"#define {U}_NUM_PARAMS {lay.n_params}",
            "",
            f"/* structural sizes of the {lay.layout.name} layout */",
            *size_defs,
            "",
            "/* where each block of the controller state lies in cs (offset, length) */",
            *state_defs,
            "",
            f"typedef {real} {P}_real;",
            "",
            "/* The controller state: all of it; no global mutable state exists. */",
            "typedef struct {",
            f"    {P}_real cs[{U}_NUM_STATE]; /* blocks: {', '.join(state_doc)} */",
            f"    unsigned long k; /* steps since {P}_init */",
            "    int c_s; /* steps since the last adaptation */",
            f"}} {P}_state;",
            "",
            "/* Start the controller from the first measurement y (NUM_Y values) and",
            f" * reference ref (NUM_REF values); call once, then {P}_step at once with the",
            " * same y and ref. */",
            f"void {P}_init({P}_state *s, const {P}_real *y, const {P}_real *ref);",
            "",
            "/* One step of length H_STEP: adapts every SAMPLE_STEPS calls (on the first",
            " * call first), writes the control u (NUM_U values) to hold over the step, and",
            " * advances the controller state.  y and ref are the values at the step's start. */",
            f"void {P}_step({P}_state *s, const {P}_real *y, const {P}_real *ref, {P}_real *u);",
            "",
            "#ifdef __cplusplus",
            "}",
            "#endif",
            "",
            f"#endif /* {guard} */",
            "",
        ]
    )

    # ---- source
    pc_lines = []
    for name, _shape in lay.layout.params:
        sl = lay.param_slice(name)
        shp = lay.param_shape(name)
        if sl.stop == sl.start:
            pc_lines.append(f"    /* {name}: empty {shp} */")
            continue
        pc_lines.append(
            f"    /* {name}: shape {shp if shp else 'scalar'}, offset {sl.start}, row-major */"
        )
        vals = [_lit(v, precision) for v in pc[sl]]
        for i in range(0, len(vals), 4):
            pc_lines.append("    " + ", ".join(vals[i : i + 4]) + ",")
    offset_defs = [f"#define {names[k]} {v}" for k, v in consts.items() if k.startswith("o_")]
    zero = _lit(0.0, precision)
    src = "\n".join(
        [
            block,
            "",
            "/* ISO C99, no dynamic memory, no global mutable state.  For results equal to",
            " * the simulation bit for bit compile without contraction of a * b + c into",
            " * fused multiply-adds (GCC: -std=c99 or -ffp-contract=off). */",
            "#if defined(__clang__)",
            "#pragma STDC FP_CONTRACT OFF",
            "#endif",
            "",
            f'#include "{P}.h"',
            *(["#include <math.h>"] if uses_math else []),
            "",
            "/* offsets of the parameter blocks in pc */",
            *offset_defs,
            "",
            "/* the packed parameters, computed by l1coord (one block per layout entry) */",
            f"static const {P}_real {P}_pc[{U}_NUM_PARAMS] = {{",
            *pc_lines,
            "};",
            "",
            *int_helpers,
            "",
            code,
            "",
            f"void {P}_init({P}_state *s, const {P}_real *y, const {P}_real *ref)",
            "{",
            f"    {P}_ctrl_init({zero}, y, ref, {P}_pc, s->cs);",
            "    s->k = 0UL;",
            "    s->c_s = 0;",
            "}",
            "",
            f"void {P}_step({P}_state *s, const {P}_real *y, const {P}_real *ref, {P}_real *u)",
            "{",
            f"    const {P}_real t = ({P}_real)((double)s->k * {U}_H_STEP);",
            "    if (s->c_s == 0) {",
            f"        {P}_ctrl_sample(t, y, ref, {P}_pc, s->cs);",
            "    }",
            "    s->c_s += 1;",
            f"    if (s->c_s == {U}_SAMPLE_STEPS) {{",
            "        s->c_s = 0;",
            "    }",
            f"    {P}_ctrl_control(t, y, ref, {P}_pc, s->cs, u);",
            f"    {P}_ctrl_advance(t, y, ref, u, {P}_pc, s->cs);",
            "    s->k += 1UL;",
            "}",
            "",
        ]
    )
    src = re.sub(r"\n{3,}", "\n\n", src)

    fmt = "%lf" if precision == "double" else "%f"
    pfmt = "%.17g" if precision == "double" else "%.9g"
    example = "\n".join(
        [
            f"/* Example: drive {P}_step from standard input, one step per line.",
            f" * Each line holds {n_y} measurement(s) y then {n_ref} reference value(s);",
            f" * the program prints the {n_u} control value(s) u of that step.  On a flight",
            f" * computer call {P}_step from a task running every {h!r} s instead",
            " * (docs/export.md).",
            f" * Build: cc -std=c99 -O2 example_main.c {P}.c -o example"
            + (" -lm" if uses_math else ""),
            " */",
            "#include <stdio.h>",
            f'#include "{P}.h"',
            "",
            "static int read_values(int n, " + f"{P}_real *v)",
            "{",
            "    int i;",
            "    for (i = 0; i < n; ++i) {",
            f'        if (scanf("{fmt}", &v[i]) != 1) {{',
            "            return 0;",
            "        }",
            "    }",
            "    return 1;",
            "}",
            "",
            "int main(void)",
            "{",
            f"    {P}_state s;",
            f"    {P}_real y[{U}_NUM_Y];",
            f"    {P}_real ref[{U}_NUM_REF];",
            f"    {P}_real u[{U}_NUM_U];",
            "    int first = 1;",
            "    int i;",
            f"    while (read_values({U}_NUM_Y, y) && read_values({U}_NUM_REF, ref)) {{",
            "        if (first) {",
            f"            {P}_init(&s, y, ref);",
            "            first = 0;",
            "        }",
            f"        {P}_step(&s, y, ref, u);",
            f"        for (i = 0; i < {U}_NUM_U; ++i) {{",
            f'            printf(i + 1 < {U}_NUM_U ? "{pfmt} " : "{pfmt}\\n", '
            + ("u[i]" if precision == "double" else "(double)u[i]")
            + ");",
            "        }",
            "    }",
            "    return 0;",
            "}",
            "",
        ]
    )
    files = {f"{P}.h": header, f"{P}.c": src, "example_main.c": example}
    result = CExport(
        prefix=P,
        files=files,
        h=h,
        T_s=float(T_s),
        precision=precision,
        n_y=n_y,
        n_ref=n_ref,
        n_u=n_u,
        n_state=n_state,
        sample_steps=n_sample,
        state_offsets={
            name: (lay.state_slice(name).start, lay.state_slice(name).stop)
            for name, *_ in lay.layout.state
        },
    )
    if out is not None:
        result.write(out)
    return result
