"""Generate, cache and import the compiled loop of one closed loop.

A loop *template* (Python source whose functions are ``@njit(cache=True)``) is
combined with the *kernels* of the models and controllers of one closed loop
into one generated module.  Library kernels are imported by module and name;
functions defined where they cannot be imported again (``__main__``, a notebook)
are copied into the module.  The module's file name carries a SHA-256 of
everything that can change the machine code:

* the template source,
* every kernel's source, as the whole source file of its module,
* all l1coord source files,
* the Python, NumPy and Numba versions.

So editing a user's plant, or the library, gives a new module and a fresh
compile; an unchanged loop is loaded from Numba's on-disk cache in a fraction
of a second, in any process.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import inspect
import os
import pathlib
import sys
import tempfile
import textwrap
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import ModuleType

from ..errors import CompilationError, ParameterTypeError, describe

__all__ = ["Kernel", "compile_loop", "cache_dir", "jit_disabled", "controller_kernels",
           "size_constants"]

_PKG_ROOT = pathlib.Path(__file__).resolve().parent.parent


def jit_disabled() -> bool:
    """True when Numba runs functions as plain Python (``NUMBA_DISABLE_JIT=1``)."""
    from numba.core import config

    return bool(config.DISABLE_JIT)


def cache_dir() -> pathlib.Path:
    """Directory of generated loop modules: ``$L1COORD_CACHE_DIR`` or ``~/.cache/l1coord``."""
    env = os.environ.get("L1COORD_CACHE_DIR")
    if env:
        return pathlib.Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "l1coord"


@dataclass(frozen=True)
class Kernel:
    """A kernel function bound to a name in a generated module.

    Parameters
    ----------
    func : callable, optional
        A plain Python function (or a ``numba.njit`` dispatcher).
    source : str, optional
        Instead of ``func``: the source of one generated ``def``.
    constants : dict of str to int or float, optional
        Structural sizes to bake into a copy of ``func``: every assignment to
        one of these names in the function body is replaced by the constant,
        so Numba can unroll loops over them.  Sizes are structure, not
        parameters: a different size is a different compiled loop.
    returns : int or None
        ``None`` when ``func`` writes its result in place into its last argument
        (the library convention).  An integer ``n`` marks a user function of the
        convenient form that *returns* its result from ``n`` arguments; the
        generated module then wraps it in an in-place adapter with one extra
        output argument.
    role : str
        What the function is for (``"plant derivative"``, ...); used in messages.
    """

    func: Callable | None = None
    returns: int | None = None
    role: str = "kernel"
    source: str | None = None
    constants: dict | None = None

    def __post_init__(self):
        if (self.func is None) == (self.source is None):
            raise ParameterTypeError(describe("Kernel", "exactly one of func and source",
                                              (self.func, self.source)))
        if self.func is not None and not callable(self.func):
            raise ParameterTypeError(describe(self.role, "a function", self.func))


def size_constants(offsets: Callable, names: tuple[str, ...], header) -> dict[str, int]:
    """Structural constants of a controller, for :class:`Kernel` ``constants``.

    ``offsets`` is the (``numba.njit``) function that the kernels call to read
    their sizes and parameter offsets from the header of their parameter vector;
    it is evaluated here in plain Python on ``header`` and its results are
    named by ``names``.
    """
    return dict(zip(names, _py_func(offsets)(header)))


def controller_kernels(init: Callable, sample: Callable, control: Callable, advance: Callable,
                       *, constants: dict | None = None, name: str = "controller"
                       ) -> dict[str, Kernel]:
    """The four kernels of a controller (docs/kernels.md), each specialised to ``constants``."""
    roles = {"ctrl_init": (init, "init"), "ctrl_sample": (sample, "sample"),
             "ctrl_control": (control, "control law"), "ctrl_advance": (advance, "advance")}
    return {alias: Kernel(func, role=f"{name} {role}", constants=constants)
            for alias, (func, role) in roles.items()}


@functools.lru_cache(maxsize=1)
def _package_digest() -> str:
    h = hashlib.sha256()
    for path in sorted(_PKG_ROOT.rglob("*.py")):
        h.update(str(path.relative_to(_PKG_ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _py_func(func: Callable) -> Callable:
    return getattr(func, "py_func", func)


def _is_importable(func: Callable) -> bool:
    mod = getattr(func, "__module__", None)
    if not mod or mod == "__main__" or mod not in sys.modules:
        return False
    qual = getattr(func, "__qualname__", "")
    if "<" in qual or "." in qual:  # lambdas, nested functions, methods
        return False
    module = sys.modules[mod]
    if getattr(module, "__file__", None) is None:
        return False
    return getattr(module, func.__name__, None) is func


def _function_source(func: Callable, role: str) -> str:
    try:
        src = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        raise CompilationError(
            f"{role} {getattr(func, '__name__', func)!r}: its source code is not available, "
            "so it cannot be compiled; define it with 'def' in a file or notebook cell") from None
    return src


def _embedded_source(func: Callable, new_name: str, role: str) -> str:
    """The source of ``func`` renamed to ``new_name``, decorators stripped."""
    src = _function_source(func, role)
    tree = ast.parse(src)
    defs = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    if len(defs) != 1:
        raise CompilationError(
            f"{role} {func.__name__!r}: expected a function defined with 'def', got "
            f"source that is not a single function (lambdas cannot be compiled here)")
    defs[0].name = new_name
    defs[0].decorator_list = []
    return ast.unparse(defs[0])


class _DropAssignments(ast.NodeTransformer):
    def __init__(self, names):
        self.names = set(names)

    def visit_Assign(self, node):
        targets = []
        for tgt in node.targets:
            elts = tgt.elts if isinstance(tgt, ast.Tuple) else [tgt]
            targets.extend(e.id for e in elts if isinstance(e, ast.Name))
        if targets and set(targets) <= self.names:
            return None
        return node


def _specialised_source(func: Callable, new_name: str, constants: Mapping[str, float],
                        role: str) -> str:
    """Copy of ``func`` with the structural ``constants`` assigned as literals."""
    return _specialised_source_cached(func, new_name, tuple(constants.items()), role)


@functools.lru_cache(maxsize=512)
def _specialised_source_cached(func: Callable, new_name: str, constants: tuple,
                               role: str) -> str:
    constants = dict(constants)
    src = _function_source(func, role)
    tree = ast.parse(src)
    fdef = tree.body[0]
    fdef.name = new_name
    fdef.decorator_list = []
    fdef = _DropAssignments(constants).visit(fdef)
    body = [stmt for stmt in fdef.body
            if not (isinstance(stmt, ast.Expr) and isinstance(getattr(stmt, "value", None),
                                                             ast.Constant))]
    assigns = [ast.parse(f"{k} = {v!r}").body[0] for k, v in constants.items()]
    fdef.body = assigns + body
    ast.fix_missing_locations(fdef)
    return ast.unparse(fdef)


@functools.lru_cache(maxsize=1024)
def _kernel_digest(func: Callable) -> str:
    func = _py_func(func)
    h = hashlib.sha256()
    h.update(f"{getattr(func, '__module__', '')}:{getattr(func, '__qualname__', '')}".encode())
    mod = sys.modules.get(getattr(func, "__module__", "") or "")
    path = getattr(mod, "__file__", None) if mod is not None else None
    if path and os.path.exists(path) and _is_importable(func):
        h.update(pathlib.Path(path).read_bytes())
    else:
        try:
            h.update(inspect.getsource(func).encode())
        except (OSError, TypeError):
            h.update(repr(func.__code__.co_code).encode())
    return h.hexdigest()


_IMPORTS = """# Generated by l1coord.sim.codegen: one closed loop, compiled as a whole.
import math
import numpy as np
from numba import njit, prange
from importlib import import_module as _import_module
"""


def _bindings(kernels: Mapping[str, Kernel]) -> tuple[str, list[str]]:
    """Lines binding each alias to its compiled kernel, and the copied user sources."""
    lines: list[str] = []
    user_blocks: list[str] = []
    for alias, kern in kernels.items():
        if kern.source is not None:
            target = f"_gen_{alias}"
            tree = ast.parse(textwrap.dedent(kern.source))
            tree.body[0].name = target
            user_blocks.append(ast.unparse(tree.body[0]))
            lines.append(f"{alias} = njit({target}, inline='always')")
            continue
        func = _py_func(kern.func)
        if kern.constants:
            target = f"_spec_{alias}"
            user_blocks.append(_specialised_source(func, target, kern.constants, kern.role))
        elif _is_importable(func):
            target = f"_src_{alias}"
            lines.append(f"{target} = getattr(_import_module({func.__module__!r}), "
                         f"{func.__name__!r})")
            lines.append(f"{target} = getattr({target}, 'py_func', {target})")
        else:
            target = f"_user_{alias}"
            user_blocks.append(_embedded_source(func, target, kern.role))
        if kern.returns is None:
            lines.append(f"{alias} = njit({target}, inline='always')")
        else:
            args = ", ".join(f"a{i}" for i in range(kern.returns))
            lines.append(f"{target}_j = njit({target})")
            lines.append("")
            lines.append("@njit")
            lines.append(f"def {alias}({args}, out):")
            lines.append(f"    res = {target}_j({args})")
            lines.append("    for i in range(out.shape[0]):")
            lines.append("        out[i] = res[i]")
            lines.append("")
    return "\n".join(lines), user_blocks


def compile_loop(template: str, kernels: Mapping[str, Kernel], *, name: str) -> ModuleType:
    """Write (once) and import the module of one closed loop.

    Parameters
    ----------
    template : str
        Source of the loop functions.  It refers to each kernel by its alias
        in ``kernels`` and may use ``math``, ``np``, ``njit`` and ``prange``.
    kernels : mapping of str to Kernel
        Alias -> kernel.  Aliases must be valid identifiers.
    name : str
        Readable prefix of the generated module's name.

    Returns
    -------
    module
        The imported module; its loop functions compile on first call, or load
        from Numba's cache when the same module was compiled before.
    """
    for alias in kernels:
        if not alias.isidentifier():
            raise ParameterTypeError(describe("kernels", "identifier aliases", alias))
    binds, user_blocks = _bindings(kernels)
    # copied user functions come before the aliases that wrap them
    source = "\n\n".join([_IMPORTS, *user_blocks, binds, textwrap.dedent(template)])

    import numba
    import numpy

    h = hashlib.sha256()
    h.update(source.encode())
    for kern in kernels.values():
        if kern.func is not None:
            h.update(_kernel_digest(kern.func).encode())
    h.update(_package_digest().encode())
    h.update(f"{sys.version_info[:3]}|{numpy.__version__}|{numba.__version__}".encode())
    digest = h.hexdigest()[:20]
    modname = f"l1coord_loop_{name}_{digest}"
    if modname in sys.modules:
        return sys.modules[modname]

    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompilationError(f"cannot create the loop cache directory {str(directory)!r}: "
                               f"{exc.strerror}; set L1COORD_CACHE_DIR to a writable "
                               "directory") from None
    path = directory / f"{modname}.py"
    if not path.exists() or path.read_text() != source:
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(modname, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[modname]
        users = [k for k in kernels.values()
                 if k.func is not None and not _is_importable(_py_func(k.func))]
        names = ", ".join(f"{k.role} {_py_func(k.func).__name__!r}" for k in users) or "kernels"
        raise CompilationError(f"could not build the compiled loop for {names}: "
                               f"{type(exc).__name__}: {exc}") from exc
    return module


def numba_reason(exc: Exception) -> str:
    """The informative lines of a Numba compilation error, on one line."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    key = [ln for ln in lines if any(w in ln for w in (
        "Untyped global", "Unknown attribute", "No implementation", "Cannot determine",
        "Invalid use", "non-precise type"))]
    return " ".join((key or lines)[:3])


def diagnose(kernels: Mapping[str, Kernel], signatures: Mapping[str, tuple]) -> str | None:
    """Compile each user kernel alone to find the one Numba rejects.

    Returns a one-paragraph explanation naming the function, or ``None`` when
    every user kernel compiles on its own.
    """
    import numba

    for alias, kern in kernels.items():
        if kern.func is None:
            continue
        func = _py_func(kern.func)
        sig = signatures.get(alias)
        if sig is None or _is_importable(func) and func.__module__.startswith("l1coord."):
            continue
        try:
            numba.njit(func).compile(sig)
        except Exception as exc:  # numba raises many error classes
            detail = numba_reason(exc)
            return (f"{kern.role} {func.__name__!r} could not be compiled by Numba: {detail}. "
                    "Kernels may use only numbers, NumPy arrays, 'math' and supported NumPy "
                    "functions, and must not call plain Python functions or objects")
    return None
