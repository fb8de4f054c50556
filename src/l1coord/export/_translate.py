"""Translation of the engine's controller kernels from Python to C99.

The compiled engine runs a controller through its kernels (docs/kernels.md):
plain Python functions over float64 arrays that Numba compiles without
``fastmath``, so every floating-point operation is evaluated in the order the
source writes it.  This module translates the same functions into C, statement
by statement and operation by operation, so that the exported code performs the
engine's arithmetic in the engine's order: a C compiler that does not contract
``a * b + c`` into a fused multiply-add (ISO C mode, ``-ffp-contract=off``)
then gives bit-identical results in double precision.

The accepted language is the one the library's kernels are written in:

* statements: assignment to a name or an array element, augmented assignment
  (``+= -= *= /=``), ``for`` over ``range`` with a literal step, ``if``/``else``,
  ``continue``, ``break``, ``return`` (a value only in a helper), ``pass``, a call
  of another kernel as a statement;
* expressions: ``int`` and ``float`` literals, names, array elements, ``x.shape[0]``,
  ``+ - * /`` (``/`` is true division), ``//`` and ``%`` on integers (with Python's
  floor semantics), unary ``-``/``+``/``not``, comparisons, ``and``/``or``,
  ``abs``, ``float``, ``min``/``max`` of two values, ``math.sqrt``/``exp``/``sin``/
  ``cos``/``tanh``/``fabs``, and calls of the kernels a kernel uses, with whole
  arrays or slices ``a[lo:hi]`` as array arguments.

Anything else is refused with :class:`~l1coord.errors.ValidationError` naming the
kernel and the construct, never translated approximately.  A name keeps one type
(integer or real) in a function; a loop variable is not read after its loop.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from ..errors import ValidationError

__all__ = ["CTranslator", "ArrayArg"]

_C_RESERVED = frozenset(
    """auto break case char const continue default do double else enum extern float for goto
    if inline int long register restrict return short signed sizeof static struct switch
    typedef union unsigned void volatile while _Bool _Complex _Imaginary main abs fabs sqrt
    exp sin cos tanh fabsf sqrtf expf sinf cosf tanhf NULL errno assert""".split()
)

_MATH = {"sqrt", "exp", "sin", "cos", "tanh", "fabs"}

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
_AUGOPS = {ast.Add: "+=", ast.Sub: "-=", ast.Mult: "*=", ast.Div: "/="}

INT, REAL, ARRAY = "int", "real", "array"


@dataclass(frozen=True)
class ArrayArg:
    """An array parameter of a translated function.

    Parameters
    ----------
    length : str
        C expression of the array's length (what ``x.shape[0]`` becomes).
    """

    length: str


@dataclass
class _Func:
    name: str  # C name
    params: list  # (py name, kind, C declaration)
    body: list = field(default_factory=list)
    ret: str | None = None
    written: set = field(default_factory=set)


class CTranslator:
    """Translates kernels (and the kernels they call) into C functions.

    Parameters
    ----------
    real : {"double", "float"}
        The C type of every real value.
    prefix : str
        Prefix of the generated helper-function names.
    constants : mapping of str to str
        Names replaced by a C expression wherever a kernel reads them (the
        layout's sizes and offsets, as enumeration constants).
    resolve : callable
        ``resolve(name, func)`` -> the Python function a kernel ``func`` calls by
        ``name`` (a kernel it uses), or ``None`` when the name is not a kernel.
    """

    def __init__(
        self,
        real: str,
        prefix: str,
        constants: Mapping[str, str],
        resolve: Callable[[str, Callable], Callable | None],
    ):
        self.real = real
        self.prefix = prefix
        self.constants = dict(constants)
        self.resolve = resolve
        self.helpers: dict[tuple, _Func] = {}
        self.helper_order: list[_Func] = []
        self._int_helpers_used: set[str] = set()
        self._tmp = 0

    # ----------------------------------------------------------------- public
    def kernel(
        self,
        func: Callable,
        c_name: str,
        params: list[tuple[str, str, ArrayArg | None, bool]],
        *,
        role: str,
    ) -> str:
        """The C definition of one controller kernel.

        ``params``: one ``(python name, kind, array info, const)`` per argument,
        kind ``"int"``, ``"real"`` or ``"array"``; ``const`` marks an array the
        kernel must not write (refused when it does).
        """
        fdef = self._parse(func, role)
        names = [a.arg for a in fdef.args.args]
        if len(names) != len(params):
            raise ValidationError(
                f"{role} {func.__name__!r}: expected {len(params)} arguments, has {len(names)}"
            )
        env = {}
        lengths = {}
        decl = []
        consts = {}
        for py, (_, kind, arr, const) in zip(names, params):
            env[py] = kind
            if kind == ARRAY:
                lengths[py] = arr.length
                consts[py] = const
        fn = _Func(c_name, [])
        fn.is_kernel = True
        body = self._function(fdef, env, lengths, fn, func=func, role=f"{role} {func.__name__!r}")
        for py, (_, kind, _arr, const) in zip(names, params):
            cname = self._cname(py)
            if kind == ARRAY:
                if const and py in fn.written:
                    raise ValidationError(f"{role} {func.__name__!r} writes its input array {py!r}")
                decl.append(f"{'const ' if const else ''}{self.real} *{cname}")
            else:
                decl.append(f"{self.real if kind == REAL else 'int'} {cname}")
        head = f"static void {c_name}({', '.join(decl)})"
        return head + "\n" + body

    def helper_definitions(self) -> list[str]:
        """The C definitions of every helper translated so far, callees first."""
        out = []
        for fn in self.helper_order:
            ret = fn.ret or "void"
            decl = ", ".join(p[2] for p in fn.params)
            out.append(f"static {ret} {fn.name}({decl})\n" + "\n".join(fn.body))
        return out

    # ---------------------------------------------------------------- parsing
    def _parse(self, func: Callable, role: str) -> ast.FunctionDef:
        func = getattr(func, "py_func", func)
        try:
            src = textwrap.dedent(inspect.getsource(func))
        except (OSError, TypeError):
            raise ValidationError(
                f"{role} {getattr(func, '__name__', func)!r}: its source is not available, "
                "so it cannot be translated to C"
            ) from None
        tree = ast.parse(src)
        fdef = tree.body[0]
        if not isinstance(fdef, ast.FunctionDef):
            raise ValidationError(f"{role}: expected a function defined with 'def'")
        a = fdef.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs:
            raise ValidationError(
                f"{role} {fdef.name!r}: only plain positional arguments can be translated"
            )
        return fdef

    def _cname(self, name: str) -> str:
        return name + "_" if name in _C_RESERVED or name.startswith(self.prefix) else name

    def _refuse(self, node, what: str):
        line = getattr(node, "lineno", "?")
        raise ValidationError(
            f"{self._role}: cannot translate {what} to C (line {line} of the function); "
            "the exporter translates the library's kernel language only"
        )

    # --------------------------------------------------------------- function
    def _function(self, fdef, env, lengths, fn: _Func, *, func, role: str, voids=()) -> str:
        saved = getattr(self, "_role", None), getattr(self, "_env", None)
        saved_fn = getattr(self, "_fn", None)
        saved_len = getattr(self, "_lengths", None)
        saved_func = getattr(self, "_func", None)
        saved_reads = getattr(self, "_reads", None)
        self._func = getattr(func, "py_func", func)
        self._role = role
        self._fn = fn
        self._lengths = lengths
        body = [s for s in fdef.body if not _is_docstring(s)]
        body = self._drop_layout_statements(body)
        self._env = dict(env)
        self._infer(body)
        self._check_loop_vars(body)
        params = {a.arg for a in fdef.args.args}
        self._reads = _reads(body)
        lines = ["{"]
        locals_ = sorted(k for k in self._env if k not in params and k not in self.constants)
        for k in locals_:
            t = self._env[k]
            if t == ARRAY:
                self._refuse(fdef, f"the local array {k!r}")
            ctype = "int" if t == INT else self.real
            init = "0" if t == INT else self._lit(0.0)
            lines.append(f"    {ctype} {self._cname(k)} = {init};")
        lines.extend(f"    (void){v};" for v in voids)
        for p in fdef.args.args:
            if p.arg not in self._reads:
                lines.append(f"    (void){self._cname(p.arg)};")
        for k in locals_:
            if k not in self._reads:
                lines.append(f"    (void){self._cname(k)};")
        for s in body:
            lines.extend(self._stmt(s, 1))
        lines.append("}")
        self._role, self._env = saved
        self._fn = saved_fn
        self._lengths = saved_len
        self._func = saved_func
        self._reads = saved_reads
        return "\n".join(lines)

    def _drop_layout_statements(self, body):
        """Remove ``a, b = layout_constants()``: those names read the constants."""
        out = []
        for s in body:
            if (
                isinstance(s, ast.Assign)
                and isinstance(s.value, ast.Call)
                and isinstance(s.value.func, ast.Name)
                and s.value.func.id == "layout_constants"
            ):
                tgt = s.targets[0]
                elts = tgt.elts if isinstance(tgt, (ast.Tuple, ast.List)) else [tgt]
                missing = [e.id for e in elts if e.id not in self.constants]
                if missing:
                    self._refuse(s, f"the layout constants {missing} (not in the layout)")
                continue
            out.append(s)
        return out

    # ------------------------------------------------------------ type checks
    def _infer(self, body):
        """Types of the local names: fixed point over the assignments."""
        assigns = []
        for node in _walk(body):
            if isinstance(node, ast.Assign):
                for tgt in node.targets:
                    if isinstance(tgt, ast.Name):
                        assigns.append((tgt.id, node.value))
                    elif not isinstance(tgt, ast.Subscript):
                        self._refuse(node, "an assignment to several targets")
                if len(node.targets) != 1:
                    self._refuse(node, "a chained assignment")
            elif isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name):
                assigns.append((node.target.id, ast.BinOp(node.target, node.op, node.value)))
            elif isinstance(node, ast.For):
                if not isinstance(node.target, ast.Name):
                    self._refuse(node, "a loop over several targets")
                self._env.setdefault(node.target.id, INT)
                if self._env[node.target.id] != INT:
                    self._refuse(node, f"the loop variable {node.target.id!r} of real type")
        for _ in range(len(assigns) + 2):
            changed = False
            for name, value in assigns:
                if name in self.constants:
                    self._refuse(value, f"an assignment to the layout constant {name!r}")
                t = self._type(value)
                if t is None:
                    continue
                old = self._env.get(name)
                if old is None:
                    self._env[name] = t
                    changed = True
                elif old != t:
                    self._refuse(value, f"the name {name!r} holding both {old} and {t} values")
            if not changed:
                break
        for name, value in assigns:
            if self._type(value) is None:
                self._refuse(value, f"the expression assigned to {name!r}")

    def _type(self, node):
        """``int``/``real``/``array`` of an expression, ``None`` when not yet known."""
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool):
                return INT
            if isinstance(node.value, int):
                return INT
            if isinstance(node.value, float):
                return REAL
            return None
        if isinstance(node, ast.Name):
            if node.id in self.constants:
                return INT
            return self._env.get(node.id)
        if isinstance(node, ast.BinOp):
            a, b = self._type(node.left), self._type(node.right)
            if a is None or b is None:
                return None
            if isinstance(node.op, ast.Div):
                return REAL
            return INT if a == b == INT else REAL
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Not):
                return INT
            return self._type(node.operand)
        if isinstance(node, ast.Subscript):
            if _is_shape(node):
                return INT
            return REAL
        if isinstance(node, ast.Call):
            name = _call_name(node)
            if name == "abs" and node.args:
                return self._type(node.args[0])
            if name in ("min", "max") and len(node.args) == 2:
                a, b = self._type(node.args[0]), self._type(node.args[1])
                if a is None or b is None:
                    return None
                return INT if a == b == INT else REAL
            if name in ("float",) or name in {f"math.{m}" for m in _MATH}:
                return REAL
            return REAL  # a helper's returned value
        if isinstance(node, (ast.Compare, ast.BoolOp)):
            return INT
        if isinstance(node, ast.IfExp):
            a, b = self._type(node.body), self._type(node.orelse)
            if a is None or b is None:
                return None
            return INT if a == b == INT else REAL
        return None

    def _check_loop_vars(self, body):
        loop_vars = {n.target.id for n in _walk(body) if isinstance(n, ast.For)}
        for name in loop_vars:
            for node in _walk(body):
                if isinstance(node, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id == name for t in node.targets
                ):
                    self._refuse(node, f"an assignment to the loop variable {name!r}")

        def visit(stmts, active):
            for s in stmts:
                if isinstance(s, ast.For):
                    for e in _expr_nodes(s.iter):
                        if isinstance(e, ast.Name) and e.id in loop_vars and e.id not in active:
                            self._refuse(e, f"a read of {e.id!r} after its loop")
                    visit(s.body, active | {s.target.id})
                    if s.orelse:
                        self._refuse(s, "a for-else")
                    continue
                for child in ast.iter_child_nodes(s):
                    if isinstance(child, ast.stmt):
                        continue
                    for e in _expr_nodes(child):
                        if isinstance(e, ast.Name) and e.id in loop_vars and e.id not in active:
                            self._refuse(e, f"a read of {e.id!r} outside its loop")
                for fld in ("body", "orelse"):
                    sub = getattr(s, fld, None)
                    if isinstance(sub, list) and sub and isinstance(sub[0], ast.stmt):
                        visit(sub, active)

        visit(body, frozenset())

    # ------------------------------------------------------------- statements
    def _stmt(self, s, depth) -> list[str]:
        ind = "    " * depth
        if isinstance(s, ast.Assign):
            tgt = s.targets[0]
            return [f"{ind}{self._target(tgt)} = {self._expr_as(s.value, self._ttype(tgt))};"]
        if isinstance(s, ast.AugAssign):
            op = _AUGOPS.get(type(s.op))
            if op is None:
                self._refuse(s, f"the operator {type(s.op).__name__}=")
            tt = self._ttype(s.target)
            if tt == INT and op == "/=":
                self._refuse(s, "an integer '/='")
            return [f"{ind}{self._target(s.target)} {op} {self._expr_as(s.value, tt)};"]
        if isinstance(s, ast.For):
            return self._for(s, depth)
        if isinstance(s, ast.If):
            out = [f"{ind}if ({self._cond(s.test)}) {{"]
            for b in s.body:
                out.extend(self._stmt(b, depth + 1))
            if s.orelse:
                out.append(f"{ind}}} else {{")
                for b in s.orelse:
                    out.extend(self._stmt(b, depth + 1))
            out.append(f"{ind}}}")
            return out
        if isinstance(s, ast.Continue):
            return [f"{ind}continue;"]
        if isinstance(s, ast.Break):
            return [f"{ind}break;"]
        if isinstance(s, ast.Pass):
            return []
        if isinstance(s, ast.Return):
            if s.value is None:
                return [f"{ind}return;"]
            t = self._type(s.value)
            if t not in (INT, REAL) or getattr(self._fn, "is_kernel", False):
                self._refuse(s, "a returned value of this kind")
            ctype = "int" if t == INT else self.real
            if self._fn.ret is None:
                self._fn.ret = ctype
            elif self._fn.ret != ctype:
                self._refuse(s, "returns of different types")
            return [f"{ind}return {self._expr(s.value)[0]};"]
        if isinstance(s, ast.Expr) and isinstance(s.value, ast.Call):
            return [f"{ind}{self._call(s.value, statement=True)[0]};"]
        self._refuse(s, f"the statement {type(s).__name__}")

    def _ttype(self, tgt):
        if isinstance(tgt, ast.Name):
            return self._env[tgt.id]
        return REAL

    def _target(self, tgt) -> str:
        if isinstance(tgt, ast.Name):
            if tgt.id in self._lengths or self._env.get(tgt.id) == ARRAY:
                self._refuse(tgt, f"an assignment to the array {tgt.id!r}")
            return self._cname(tgt.id)
        if isinstance(tgt, ast.Subscript):
            arr = self._array_name(tgt.value)
            self._fn.written.add(arr)
            return f"{self._cname(arr)}[{self._index(tgt.slice)}]"
        self._refuse(tgt, "this assignment target")

    def _for(self, s, depth) -> list[str]:
        ind = "    " * depth
        it = s.iter
        if not (_call_name(it) == "range" and 1 <= len(it.args) <= 3 and not it.keywords):
            self._refuse(s, "a loop over anything but range()")
        args = list(it.args)
        lo, hi, step = (ast.Constant(0), args[0], None) if len(args) == 1 else (*args[:2], None)
        if len(args) == 3:
            step = args[2]
        st = 1
        if step is not None:
            if isinstance(step, ast.UnaryOp) and isinstance(step.op, ast.USub):
                if not isinstance(step.operand, ast.Constant):
                    self._refuse(s, "a range() step that is not a literal")
                st = -step.operand.value
            elif isinstance(step, ast.Constant) and isinstance(step.value, int):
                st = step.value
            else:
                self._refuse(s, "a range() step that is not a literal")
            if st == 0 or isinstance(st, bool) or not isinstance(st, int):
                self._refuse(s, "a range() step of 0")
        for e in (lo, hi):
            if self._type(e) != INT:
                self._refuse(s, "a range() bound that is not an integer")
        v = self._cname(s.target.id)
        self._tmp += 1
        a, b = f"lo_{self._tmp}", f"hi_{self._tmp}"
        cmp = "<" if st > 0 else ">"
        inc = "++" if st == 1 else ("--" if st == -1 else None)
        incr = f"{inc}{v}" if inc else f"{v} += {st}"
        out = [
            f"{ind}{{",
            f"{ind}    const int {a} = {self._expr(lo)[0]};",
            f"{ind}    const int {b} = {self._expr(hi)[0]};",
            f"{ind}    for ({v} = {a}; {v} {cmp} {b}; {incr}) {{",
        ]
        for x in s.body:
            out.extend(self._stmt(x, depth + 2))
        out.append(f"{ind}    }}")
        out.append(f"{ind}}}")
        return out

    # ------------------------------------------------------------ expressions
    def _lit(self, value: float) -> str:
        text = repr(float(value))
        if text in ("inf", "-inf", "nan"):
            raise ValidationError(f"{self._role}: a non-finite literal {text} cannot be exported")
        if "." not in text and "e" not in text:
            text += ".0"
        return text + ("f" if self.real == "float" else "")

    def _expr_as(self, node, t) -> str:
        code, et = self._expr(node)
        if t == INT and et != INT:
            self._refuse(node, "a real value assigned to an integer")
        if t == REAL and et == INT:
            return f"({self.real})({code})"
        return code

    def _cond(self, node) -> str:
        return self._expr(node)[0]

    def _index(self, node) -> str:
        if isinstance(node, ast.Slice):
            self._refuse(node, "a slice outside a kernel call")
        code, t = self._expr(node)
        if t != INT:
            self._refuse(node, "a real array index")
        return code

    def _array_name(self, node) -> str:
        if not isinstance(node, ast.Name) or node.id not in self._lengths:
            self._refuse(node, "an element of something other than an array argument")
        return node.id

    def _expr(self, node) -> tuple[str, str]:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                return ("1" if v else "0"), INT
            if isinstance(v, int):
                return str(v), INT
            if isinstance(v, float):
                return self._lit(v), REAL
            self._refuse(node, f"the constant {v!r}")
        if isinstance(node, ast.Name):
            if node.id in self.constants:
                return self.constants[node.id], INT
            t = self._env.get(node.id)
            if t is None:
                self._refuse(node, f"the name {node.id!r} (not an argument, local or constant)")
            if t == ARRAY:
                self._refuse(node, f"the array {node.id!r} used as a value")
            return self._cname(node.id), t
        if isinstance(node, ast.Subscript):
            if _is_shape(node):
                arr = self._array_name(node.value.value)
                return f"({self._lengths[arr]})", INT
            arr = self._array_name(node.value)
            return f"{self._cname(arr)}[{self._index(node.slice)}]", REAL
        if isinstance(node, ast.BinOp):
            a, ta = self._expr(node.left)
            b, tb = self._expr(node.right)
            if isinstance(node.op, (ast.FloorDiv, ast.Mod)):
                if ta != INT or tb != INT:
                    self._refuse(node, "'//' or '%' on real values")
                fname = "floordiv" if isinstance(node.op, ast.FloorDiv) else "mod"
                self._int_helpers_used.add(fname)
                return f"{self.prefix}_{fname}({a}, {b})", INT
            op = _BINOPS.get(type(node.op))
            if op is None:
                self._refuse(node, f"the operator {type(node.op).__name__}")
            if op == "/" and ta == INT and tb == INT:
                return f"(({self.real})({a}) / ({self.real})({b}))", REAL
            if ta == INT and tb == REAL:
                a = f"({self.real})({a})"
            if tb == INT and ta == REAL:
                b = f"({self.real})({b})"
            return f"({a} {op} {b})", INT if ta == tb == INT else REAL
        if isinstance(node, ast.UnaryOp):
            a, t = self._expr(node.operand)
            if isinstance(node.op, ast.USub):
                return f"(-{a})", t
            if isinstance(node.op, ast.UAdd):
                return a, t
            if isinstance(node.op, ast.Not):
                return f"(!{a})", INT
            self._refuse(node, "the operator ~")
        if isinstance(node, ast.Compare):
            if len(node.ops) != 1:
                self._refuse(node, "a chained comparison")
            op = _CMPOPS.get(type(node.ops[0]))
            if op is None:
                self._refuse(node, f"the comparison {type(node.ops[0]).__name__}")
            a, ta = self._expr(node.left)
            b, tb = self._expr(node.comparators[0])
            if ta != tb:
                a = a if ta == REAL else f"({self.real})({a})"
                b = b if tb == REAL else f"({self.real})({b})"
            return f"({a} {op} {b})", INT
        if isinstance(node, ast.BoolOp):
            op = " && " if isinstance(node.op, ast.And) else " || "
            return "(" + op.join(self._expr(v)[0] for v in node.values) + ")", INT
        if isinstance(node, ast.Call):
            return self._call(node, statement=False)
        self._refuse(node, f"the expression {type(node).__name__}")

    def _math(self, name: str) -> str:
        return name + ("f" if self.real == "float" else "")

    def _call(self, node, *, statement: bool) -> tuple[str, str]:
        name = _call_name(node)
        if node.keywords:
            self._refuse(node, "a call with keyword arguments")
        if name == "abs" and len(node.args) == 1:
            a, t = self._expr(node.args[0])
            if t == INT:
                self._refuse(node, "abs() of an integer")
            return f"{self._math('fabs')}({a})", REAL
        if name in {f"math.{m}" for m in _MATH} and len(node.args) == 1:
            a, t = self._expr(node.args[0])
            if t == INT:
                a = f"({self.real})({a})"
            return f"{self._math(name[5:])}({a})", REAL
        if name == "float" and len(node.args) == 1:
            a, t = self._expr(node.args[0])
            return (f"({self.real})({a})" if t == INT else a), REAL
        if name in ("min", "max") and len(node.args) == 2:
            a, ta = self._expr(node.args[0])
            b, tb = self._expr(node.args[1])
            if ta != tb:
                self._refuse(node, f"{name}() of an integer and a real")
            # Python's min(a, b) is a if not b < a; max(a, b) is a if not b > a
            op = "<" if name == "min" else ">"
            return f"(({b} {op} {a}) ? {b} : {a})", ta
        if isinstance(node.func, ast.Name):
            target = self.resolve(node.func.id, self._func)
            if target is not None:
                return self._helper_call(node, target)
        self._refuse(node, f"the call of {name or 'this function'}")

    def _helper_call(self, node, target) -> tuple[str, str]:
        kinds = []
        args = []
        for a in node.args:
            if isinstance(a, ast.Subscript) and isinstance(a.slice, ast.Slice):
                arr = self._array_name(a.value)
                sl = a.slice
                if sl.step is not None or sl.lower is None or sl.upper is None:
                    self._refuse(a, "a slice without both bounds or with a step")
                lo = self._index(sl.lower)
                hi = self._index(sl.upper)
                args.append((arr, f"{self._cname(arr)} + {lo}", f"({hi}) - ({lo})"))
                kinds.append(ARRAY)
            elif isinstance(a, ast.Name) and a.id in self._lengths:
                args.append((a.id, self._cname(a.id), self._lengths[a.id]))
                kinds.append(ARRAY)
            else:
                code, t = self._expr(a)
                args.append((None, code, None))
                kinds.append(t)
        fn = self._helper(target, tuple(kinds))
        flat = []
        for (arr, ptr, length), p in zip(args, fn.params_py):
            if arr is not None:
                if p in fn.written:
                    self._fn.written.add(arr)
                flat.extend([ptr, length])
            else:
                flat.append(ptr)
        return f"{fn.name}({', '.join(flat)})", ("int" if fn.ret == "int" else REAL)

    def _helper(self, func, kinds) -> _Func:
        key = (getattr(func, "py_func", func), kinds)
        if key in self.helpers:
            return self.helpers[key]
        py = getattr(func, "py_func", func)
        fdef = self._parse(py, "kernel")
        names = [a.arg for a in fdef.args.args]
        if len(names) != len(kinds):
            self._refuse(fdef, f"a call of {py.__name__!r} with {len(kinds)} arguments")
        cname = f"{self.prefix}_{py.__name__.lstrip('_')}"
        if len(kinds) and any(f.name == cname for f in self.helper_order):
            cname += f"_{len(self.helper_order)}"
        fn = _Func(cname, [])
        fn.params_py = names
        env = {}
        lengths = {}
        for n, k in zip(names, kinds):
            env[n] = k
            if k == ARRAY:
                lengths[n] = f"{self._cname(n)}_n"
        self.helpers[key] = fn
        # the length arguments are read only through x.shape[0]
        voids = [f"{self._cname(n)}_n" for n, k in zip(names, kinds) if k == ARRAY]
        body = self._function(
            fdef, env, lengths, fn, func=py, role=f"kernel {py.__name__!r}", voids=voids
        )
        params = []
        for n, k in zip(names, kinds):
            c = self._cname(n)
            if k == ARRAY:
                const = "" if n in fn.written else "const "
                params.append((n, k, f"{const}{self.real} *{c}"))
                params.append((n, INT, f"int {c}_n"))
            else:
                params.append((n, k, f"{'int' if k == INT else self.real} {c}"))
        fn.body = body.split("\n")
        fn.params = params
        self.helper_order.append(fn)
        return fn

    def int_helpers(self) -> list[str]:
        """Python's floor division and modulo on ints, those the kernels use."""
        p = self.prefix
        defs = {
            "floordiv": f"static int {p}_floordiv(int a, int b)\n{{\n    int q = a / b;\n"
            "    if ((a % b != 0) && ((a < 0) != (b < 0))) {\n        q -= 1;\n    }\n"
            "    return q;\n}",
            "mod": f"static int {p}_mod(int a, int b)\n{{\n    int r = a % b;\n"
            "    if (r != 0 && ((r < 0) != (b < 0))) {\n        r += b;\n    }\n"
            "    return r;\n}",
        }
        return [defs[k] for k in ("floordiv", "mod") if k in self._int_helpers_used]


# ------------------------------------------------------------------ helpers
def _is_docstring(s) -> bool:
    return isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)


def _is_shape(node) -> bool:
    return (
        isinstance(node, ast.Subscript)
        and isinstance(node.value, ast.Attribute)
        and node.value.attr == "shape"
        and isinstance(node.slice, ast.Constant)
        and node.slice.value == 0
    )


def _call_name(node) -> str | None:
    if not isinstance(node, ast.Call):
        return None
    f = node.func
    if isinstance(f, ast.Name):
        return f.id
    if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
        return f"{f.value.id}.{f.attr}"
    return None


def _walk(body):
    for s in body:
        yield from ast.walk(s)


def _expr_nodes(node):
    yield from ast.walk(node)


def _reads(body) -> set[str]:
    """Names the C translation reads (an array's ``x.shape[0]`` becomes its length, not ``x``)."""
    out = set()
    shape_bases = {
        id(node.value)
        for node in _walk(body)
        if isinstance(node, ast.Attribute) and node.attr == "shape"
    }
    for node in _walk(body):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            if id(node) in shape_bases:
                continue
            out.add(node.id)
        elif isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
    return out
