"""Generate, cache and import the compiled loop of one closed loop.

A loop *template* (Python source whose functions are ``@njit(cache=True)``) is
combined with the *kernels* of the models and controllers of one closed loop
into one generated module.  Library kernels are imported by module and name;
a function defined where it cannot be imported again (``__main__``, a notebook,
a closure) is handed to the module as the function object itself, so it keeps
the globals of the script that defined it.  The module's file name carries a
SHA-256 of everything that can change the machine code:

* the template and the generated source,
* every kernel's code and, transitively, the code and values of the globals it
  reads (``l1coord.sim._depkey``): ``numba.njit`` helpers of other modules,
  module constants, arrays computed at import; installed packages and the
  standard library by their distribution version,
* all l1coord source files,
* the Python, NumPy and Numba versions.

So editing a user's plant, a helper it imports, or the library, gives a new
module and a fresh compile; an unchanged loop is loaded from Numba's on-disk
cache in a fraction of a second, in any process.  A kernel that reads a global
that cannot be keyed is refused (:class:`~l1coord.errors.CompilationError`).

Numba loads a cached loop by importing, by name, the module of every function
compiled into it.  A loop whose kernels call a ``numba.njit`` function of a
module that cannot be imported by name (one made with ``types.ModuleType`` and
not entered in ``sys.modules``) is therefore compiled without the on-disk cache,
once per process, as is every loop that binds a function of such a loop.

Processes that call the same new module for the first time at the same moment
(the workers of a sweep, say) compile it once: the first call is made under the
module's file lock (:func:`first_call`), so the others wait and then load the
machine code from the cache.
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import importlib.util
import inspect
import os
import pathlib
import sys
import textwrap
import types
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from ..errors import CompilationError, KernelError, ParameterTypeError, describe
from ._depkey import dependency_key, is_library_function
from ._extern import SOURCE_KEY as _EXTERN_KEY
from ._extern import external  # noqa: F401 - generated modules bind compiled kernels with it

__all__ = [
    "Kernel",
    "compile_loop",
    "first_call",
    "cache_dir",
    "jit_disabled",
    "controller_kernels",
    "kernel_name",
    "user_kernels",
    "diagnose",
    "numba_reason",
    "trial_call",
    "runtime_error",
]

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
    size : int, optional
        For the return form: the number of values the function must return
        (at most the size of the output array).  The adapter raises
        :class:`~l1coord.errors.KernelError` on any other length; without
        ``size`` the length must equal the output's.
    uses : tuple of str
        Aliases of other kernels of the same loop that this kernel calls by
        name.  These are the only names a kernel may read that its own module
        does not define: :func:`compile_loop` refuses a kernel with any other
        free name, and binds exactly the declared ones in the kernel's copy.
    bind : dict of str to str, optional
        For some of ``uses``: the alias of the module's kernel that the name stands
        for, when it differs from the name (a loop holding several controllers binds
        each one's ``ctrl_phi`` under an alias of its own).
    compiled : bool
        ``func`` is a function of another generated loop module (one that
        :func:`compile_loop` returned), bound as it is rather than as an inlined
        copy: every loop that binds it calls that one function's machine code, which
        Numba compiles once per process (and caches on disk when it is declared
        ``cache=True``) and does not compile again into each caller.  The generated
        module's name, a digest of its source, keys the loop that binds it.
    linked : bool
        With ``compiled``: link the function's code into each caller instead, as Numba
        does for any call, so the optimiser may inline it there (a function called in
        a hot loop whose caller gains from that), at the cost of compiling it again in
        each caller.
    """

    func: Callable | None = None
    returns: int | None = None
    role: str = "kernel"
    source: str | None = None
    constants: dict | None = None
    size: int | None = None
    uses: tuple[str, ...] = ()
    compiled: bool = False
    bind: dict | None = None
    linked: bool = False

    def __post_init__(self):
        if (self.func is None) == (self.source is None):
            raise ParameterTypeError(
                describe("Kernel", "exactly one of func and source", (self.func, self.source))
            )
        if self.func is not None and not callable(self.func):
            raise ParameterTypeError(describe(self.role, "a function", self.func))
        uses = tuple(self.uses)
        if not all(isinstance(u, str) and u.isidentifier() for u in uses):
            raise ParameterTypeError(describe("uses", "a tuple of kernel aliases", self.uses))
        object.__setattr__(self, "uses", uses)
        if self.bind is not None:
            if self.source is not None:
                raise ParameterTypeError(
                    describe("bind", "None for a kernel given as source", self.bind)
                )
            bind = dict(self.bind)
            if not all(
                k in uses and isinstance(v, str) and v.isidentifier() for k, v in bind.items()
            ):
                raise ParameterTypeError(
                    describe("bind", "a dict from names in 'uses' to kernel aliases", self.bind)
                )
            object.__setattr__(self, "bind", bind)
        if self.compiled and (self.constants or uses or self.returns is not None):
            raise ParameterTypeError(
                describe(
                    "Kernel",
                    "a compiled kernel without constants, uses or returns",
                    (self.constants, uses, self.returns),
                )
            )
        if self.linked and not self.compiled:
            raise ParameterTypeError(describe("linked", "True only with compiled=True", True))
        if self.compiled and _generated_module_of(self.func) is None:
            raise ParameterTypeError(
                describe(
                    "func",
                    "a function of a module built by l1coord.sim.codegen.compile_loop "
                    "(compiled=True)",
                    getattr(self.func, "__module__", self.func),
                )
            )

    def python_function(self) -> Callable:
        """The kernel as a plain Python function: ``func`` itself (a dispatcher's Python
        function), or the one ``def`` of ``source`` executed with ``math`` and ``numpy``
        as ``np`` in its namespace.  Constants and aliases are not applied."""
        if self.source is None:
            return _py_func(self.func)
        import math

        ns: dict = {"math": math, "np": np}
        exec(compile(self.source, f"<{self.role}>", "exec"), ns)  # noqa: S102 - library source
        return next(v for k, v in ns.items() if callable(v) and k not in ("math", "np"))


def controller_kernels(
    init: Callable,
    sample: Callable,
    control: Callable,
    advance: Callable,
    *,
    constants: dict | None = None,
    name: str = "controller",
    uses: tuple[str, ...] = (),
) -> dict[str, Kernel]:
    """The four kernels of a controller (docs/kernels.md), each specialised to ``constants``
    and calling the kernels ``uses`` by alias."""
    roles = {
        "ctrl_init": (init, "init"),
        "ctrl_sample": (sample, "sample"),
        "ctrl_control": (control, "control law"),
        "ctrl_advance": (advance, "advance"),
    }
    return {
        alias: Kernel(func, role=f"{name} {role}", constants=constants, uses=uses)
        for alias, (func, role) in roles.items()
    }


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


def _generated_module_of(func) -> str | None:
    """The name of the generated loop module that defines ``func`` under its own name,
    or ``None``."""
    mod = getattr(func, "__module__", None) or ""
    name = getattr(_py_func(func), "__name__", None)
    module = sys.modules.get(mod)
    if not mod.startswith("l1coord_loop_") or module is None or name is None:
        return None
    return mod if getattr(module, name, None) is func else None


def _generated(modname: str) -> ModuleType:
    """The generated loop module ``modname`` of this process (used by generated modules
    that bind a function with ``Kernel(func, compiled=True)``)."""
    try:
        return sys.modules[modname]
    except KeyError:
        raise CompilationError(
            f"the generated loop module refers to the loop module {modname!r}, which this "
            "process has not built; build loops with l1coord.sim.codegen.compile_loop"
        ) from None


def kernel_name(kern: Kernel) -> str:
    """``"plant function 'f'"``: the kernel's role and its function's name, for messages."""
    if kern.func is None:
        return kern.role
    return f"{kern.role} {getattr(_py_func(kern.func), '__name__', kern.func)!r}"


def user_kernels(kernels: Mapping[str, Kernel]) -> dict[str, Kernel]:
    """The kernels of ``kernels`` whose function is not part of l1coord (alias -> kernel)."""
    return {
        alias: k
        for alias, k in kernels.items()
        if k.func is not None and not k.compiled and not is_library_function(_py_func(k.func))
    }


@functools.lru_cache(maxsize=512)
def _source_of(func: Callable) -> str:
    # the source of one function object, read once: a loop over many agents' controllers
    # asks for the same few kernels thousands of times
    return textwrap.dedent(inspect.getsource(func))


def _function_source(func: Callable, role: str) -> str:
    name = getattr(func, "__name__", func)
    try:
        src = _source_of(func)
    except (OSError, TypeError):
        raise CompilationError(
            f"{role} {name!r}: its source code is not available, "
            "so it cannot be compiled; define it with 'def' in a file or notebook cell"
        ) from None
    # the source is read from the file at the lines the function was compiled from: a
    # file edited since its module was imported would give another function's text
    try:
        first = ast.parse(src).body[0]
    except (SyntaxError, IndexError):
        first = None
    if isinstance(first, ast.FunctionDef) and first.name != name:
        raise CompilationError(
            f"{role} {name!r}: the file of its module changed since the module was "
            f"imported (its lines now hold {first.name!r}); restart Python to use the "
            "edited file"
        )
    return src


def _specialised_source(
    func: Callable, new_name: str, constants: Mapping[str, float], role: str
) -> str:
    """Copy of ``func`` with the structural ``constants`` assigned as literals."""
    return _specialised_source_cached(func, new_name, tuple(constants.items()), role)


def _assigned_names(stmt: ast.stmt) -> list[str] | None:
    """Names bound by ``a = ...`` or ``a, b = ...``; ``None`` for any other statement."""
    if not isinstance(stmt, ast.Assign) or len(stmt.targets) != 1:
        return None
    tgt = stmt.targets[0]
    elts = tgt.elts if isinstance(tgt, (ast.Tuple, ast.List)) else [tgt]
    if not elts or not all(isinstance(e, ast.Name) for e in elts):
        return None
    return [e.id for e in elts]


@functools.lru_cache(maxsize=512)
def _specialised_source_cached(func: Callable, new_name: str, constants: tuple, role: str) -> str:
    constants = dict(constants)
    src = _function_source(func, role)
    tree = ast.parse(src)
    fdef = tree.body[0]
    if not isinstance(fdef, ast.FunctionDef):
        raise CompilationError(
            f"{role} {func.__name__!r}: expected a function defined with "
            "'def' to specialise to its sizes"
        )
    fdef.name = new_name
    fdef.decorator_list = []
    body = []
    bound: set[str] = set()
    for stmt in fdef.body:
        if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant):
            continue  # docstring
        names = _assigned_names(stmt)
        if (
            names
            and isinstance(stmt.value, ast.Call)
            and set(names) <= set(constants)
            and not bound & set(names)
            and len(set(names)) == len(names)
        ):
            # the statement reading the sizes: the same names, bound to their literals
            for k in names:
                body.append(ast.parse(f"{k} = {constants[k]!r}").body[0])
            bound.update(names)
            continue
        body.append(stmt)
    fdef.body = body or [ast.Pass()]
    ast.fix_missing_locations(fdef)
    return ast.unparse(fdef)


# Objects handed to generated modules: key -> function, or globals of a copied function.
# Generated files name only the (deterministic) key, so their text is the same in every
# process; compile_loop registers the objects before it imports the module.
_REGISTRY: dict[str, object] = {}


def _registered(key: str):
    """The object registered under ``key`` (used by generated modules)."""
    try:
        return _REGISTRY[key]
    except KeyError:
        raise CompilationError(
            f"the generated loop module refers to {key!r}, which this "
            "process has not registered; build loops with "
            "l1coord.sim.codegen.compile_loop"
        ) from None


def _with_globals(copy: types.FunctionType, key: str, module: str) -> types.FunctionType:
    """``copy`` (a specialised copy of a function) reading a copy of the original's globals.

    :func:`_link` adds the generated module's names (the kernel aliases) when the
    module has run; Numba reads the globals when it compiles, after that.  The
    copy's globals carry the generated ``module``'s name: Numba's on-disk cache
    names a compiled function's environment by its module, which must be
    importable in the process that loads the cache.
    """
    globs = dict(_registered(key))
    globs["__name__"] = module
    return types.FunctionType(copy.__code__, globs, copy.__name__, copy.__defaults__)


def _rebound(key: str, module: str) -> types.FunctionType:
    """The registered user function ``key``, its globals copied under the generated
    ``module``'s name (see :func:`_with_globals`): a function of a module that is not in
    ``sys.modules`` (loaded by ``importlib`` from a file) would otherwise compile into
    machine code that a new process cannot load from the cache."""
    func = _registered(key)
    globs = dict(func.__globals__)
    globs["__name__"] = module
    out = types.FunctionType(
        func.__code__, globs, func.__name__, func.__defaults__, func.__closure__
    )
    out.__kwdefaults__ = func.__kwdefaults__
    out.__qualname__ = func.__qualname__
    return out


def _link(module_globals: dict, copies: Mapping[str, tuple[tuple[str, str], ...]]) -> None:
    """Bind in each copied kernel ``name`` of a generated module exactly the aliases it
    declared (``copies``: name -> the pairs ``(name in the kernel, alias)`` of its
    ``Kernel.uses`` and ``Kernel.bind``)."""
    for name, uses in copies.items():
        ns = module_globals[name].__globals__
        for used, alias in uses:
            ns[used] = module_globals[alias]


_MODULE_NAMES = frozenset({"math", "np", "njit", "prange", "KernelError"})


@functools.lru_cache(maxsize=1024)
def _global_reads(code: types.CodeType) -> frozenset[str]:
    """Names a code object (and the code nested in it) reads as globals (memoised: a
    loop built again from the cache checks its kernels without disassembling them)."""
    import dis

    names = {
        ins.argval
        for ins in dis.get_instructions(code)
        if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")
    }
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_reads(const)
    return frozenset(names)


@functools.lru_cache(maxsize=256)
def _source_code(source: str) -> types.CodeType:
    """The code object of the function a kernel's source defines."""
    fdef = ast.parse(textwrap.dedent(source)).body[0]
    code = compile(ast.Module(body=[fdef], type_ignores=[]), "<kernel>", "exec")
    return next(c for c in code.co_consts if isinstance(c, types.CodeType))


def _target(kern: Kernel, name: str) -> str:
    """The alias that the name ``name`` of ``kern.uses`` stands for."""
    return (kern.bind or {}).get(name, name)


def _check_free_names(alias: str, kern: Kernel, aliases) -> None:
    """Refuse a kernel that reads a name neither its module defines nor it declares in ``uses``."""
    import builtins

    if kern.compiled:  # compiled in its own module, against that module's names
        return
    for u in kern.uses:
        target = _target(kern, u)
        if target not in aliases:
            raise CompilationError(
                f"{kernel_name(kern)} declares that it calls the kernel {target!r}, which "
                f"this loop does not bind (its kernels: {', '.join(sorted(aliases))})"
            )
    if kern.source is not None:
        code = _source_code(kern.source)
        known = _MODULE_NAMES | set(kern.uses)
    else:
        func = _py_func(kern.func)
        code = func.__code__
        known = set(_original_globals(func)) | set(kern.uses)
    free = sorted(n for n in _global_reads(code) - known if not hasattr(builtins, n))
    if free:
        raise CompilationError(
            f"{kernel_name(kern)} reads {', '.join(map(repr, free))}, defined neither in its "
            "module nor among the kernels it declares in 'uses'; import it in the kernel's "
            "module, or declare the kernel alias it names"
        )


def _original_globals(func: Callable) -> dict:
    globs = func.__globals__
    cells = getattr(func, "__closure__", None)
    if cells:  # a copied closure reads its free variables as globals
        globs = dict(globs)
        for var, cell in zip(func.__code__.co_freevars, cells):
            try:
                globs[var] = cell.cell_contents
            except ValueError:
                pass
    return globs


_IMPORTS = """# Generated by l1coord.sim.codegen: one closed loop, compiled as a whole.
import math
import numpy as np
from numba import njit, prange
from importlib import import_module as _import_module
from l1coord.errors import KernelError
from l1coord.sim import codegen as _l1c_codegen
"""

# for a loop that calls a function Numba could not import when loading it from its cache
_UNCACHED_NJIT = "njit = _l1c_codegen.njit_without_cache\n"

#: generated modules built without Numba's on-disk cache (see the module docstring)
_UNCACHED: set[str] = set()


def njit_without_cache(*args, **options):
    """``numba.njit`` with ``cache`` off: the ``njit`` of a generated module that calls
    a function whose module cannot be imported by name."""
    import numba

    options.pop("cache", None)
    return numba.njit(*args, **options)


def _bindings(
    kernels: Mapping[str, Kernel], digests: Mapping[str, str] | None = None
) -> tuple[str, list[str], dict[str, object]]:
    """Lines binding each alias to its compiled kernel, the copied sources, and the
    objects the module reads from the registry (key -> object)."""
    digests = digests or {}
    lines: list[str] = []
    user_blocks: list[str] = []
    registry: dict[str, object] = {}
    for alias, kern in kernels.items():
        if kern.source is not None:
            target = f"_gen_{alias}"
            tree = ast.parse(textwrap.dedent(kern.source))
            tree.body[0].name = target
            user_blocks.append(ast.unparse(tree.body[0]))
            lines.append(f"{alias} = njit({target}, inline='always')")
            continue
        if kern.compiled:
            mod = _generated_module_of(kern.func)
            name = _py_func(kern.func).__name__
            target = f"getattr(_l1c_codegen._generated({mod!r}), {name!r})"
            if kern.linked:
                lines.append(f"{alias} = {target}")
            else:  # the key: a caller's machine code depends on how the call is declared
                lines.append(f"# l1coord.sim._extern {_EXTERN_KEY}")
                lines.append(f"{alias} = _l1c_codegen.external({target})")
            continue
        func = _py_func(kern.func)
        key = f"{alias}:{digests.get(alias, '')}"
        if kern.constants or kern.uses:
            target = f"_spec_{alias}"
            block = _specialised_source(func, target, kern.constants or {}, kern.role)
            registry[f"globals:{key}"] = _original_globals(func)
            user_blocks.append(
                f"{block}\n\n\n{target} = _l1c_codegen._with_globals({target}, "
                f"{'globals:' + key!r}, __name__)"
            )
        elif _is_importable(func):
            target = f"_src_{alias}"
            lines.append(
                f"{target} = getattr(_import_module({func.__module__!r}), {func.__name__!r})"
            )
            lines.append(f"{target} = getattr({target}, 'py_func', {target})")
        else:
            target = f"_user_{alias}"
            registry[f"func:{key}"] = func
            lines.append(f"{target} = _l1c_codegen._rebound({'func:' + key!r}, __name__)")
        if kern.returns is None:
            lines.append(f"{alias} = njit({target}, inline='always')")
        else:
            args = ", ".join(f"a{i}" for i in range(kern.returns))
            size = "out.shape[0]" if kern.size is None else str(int(kern.size))
            msg = f"{kernel_name(kern)} returned a number of values other than " + (
                "the size of its output" if kern.size is None else str(int(kern.size))
            )
            lines.append(f"{target}_j = njit({target})")
            lines.append("")
            lines.append("@njit")
            lines.append(f"def {alias}({args}, out):")
            lines.append(f"    res = {target}_j({args})")
            lines.append(f"    if len(res) != {size} or {size} > out.shape[0]:")
            lines.append(f"        raise KernelError({msg!r})")
            lines.append(f"    for i in range({size}):")
            lines.append("        out[i] = res[i]")
            lines.append("")
    return "\n".join(lines), user_blocks, registry


def _write_text(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically; the file's mode follows the process umask."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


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

    Raises
    ------
    CompilationError
        When a kernel reads a global that cannot be keyed (see
        ``l1coord.sim._depkey``), or the module cannot be built.
    """
    for alias in kernels:
        if not alias.isidentifier():
            raise ParameterTypeError(describe("kernels", "identifier aliases", alias))
    for alias, kern in kernels.items():
        _check_free_names(alias, kern, kernels)
    keys = {  # a compiled kernel is keyed by its module's name, in the source
        alias: dependency_key(kern.func, kernel_name(kern))
        for alias, kern in kernels.items()
        if kern.func is not None and not kern.compiled
    }
    digests = {alias: key[0] for alias, key in keys.items()}
    uncached = any(key[1] for key in keys.values()) or any(
        _generated_module_of(k.func) in _UNCACHED for k in kernels.values() if k.compiled
    )
    binds, user_blocks, registry = _bindings(kernels, digests)
    # copied user functions come before the aliases that wrap them
    imports = _IMPORTS + _UNCACHED_NJIT if uncached else _IMPORTS
    parts = [imports, *user_blocks, binds, textwrap.dedent(template)]
    copies = {
        f"_spec_{alias}": tuple((u, _target(k, u)) for u in k.uses)
        for alias, k in kernels.items()
        if k.func is not None and (k.constants or k.uses)
    }
    if copies:
        parts.append(f"_l1c_codegen._link(globals(), {copies!r})\n")
    source = "\n\n".join(parts)

    import numba
    import numpy

    h = hashlib.sha256()
    h.update(source.encode())
    for alias in sorted(digests):
        h.update(f"{alias}={digests[alias]}".encode())
    h.update(_package_digest().encode())
    h.update(f"{sys.version_info[:3]}|{numpy.__version__}|{numba.__version__}".encode())
    digest = h.hexdigest()[:20]
    modname = f"l1coord_loop_{name}_{digest}"
    if modname in sys.modules:
        return sys.modules[modname]
    if uncached:
        _UNCACHED.add(modname)
    _REGISTRY.update(registry)

    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompilationError(
            f"cannot create the loop cache directory {str(directory)!r}: "
            f"{exc.strerror}; set L1COORD_CACHE_DIR to a writable "
            "directory"
        ) from None
    path = directory / f"{modname}.py"
    if not path.exists() or path.read_text() != source:
        _write_text(path, source)
    spec = importlib.util.spec_from_file_location(modname, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[modname]
        names = ", ".join(kernel_name(k) for k in user_kernels(kernels).values()) or "kernels"
        raise CompilationError(
            f"could not build the compiled loop for {names}: {type(exc).__name__}: {exc}"
        ) from exc
    return module


#: generated modules whose first call this process has made
_CALLED: set[str] = set()


@contextlib.contextmanager
def first_call(module: ModuleType | str) -> Iterator[None]:
    """Make a generated module's first call of this process inside the block, under
    the module's file lock in :func:`cache_dir`.

    Numba compiles a module's functions on their first call and then writes the
    machine code to its cache.  Two processes making that call at once would each
    compile; under the lock the second waits and then loads the first one's machine
    code.  Later calls in the same process, and platforms without ``fcntl``, take no
    lock.  Nothing is locked when the lock file cannot be opened.
    """
    name = module if isinstance(module, str) else module.__name__
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        fcntl = None
    if name in _CALLED or fcntl is None or jit_disabled():
        yield
        return
    try:
        fd = os.open(cache_dir() / f"{name}.lock", os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
        _CALLED.add(name)
    finally:
        os.close(fd)


def numba_reason(exc: Exception) -> str:
    """The informative lines of a Numba compilation error, on one line."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    key = [
        ln
        for ln in lines
        if any(
            w in ln
            for w in (
                "Untyped global",
                "Unknown attribute",
                "No implementation",
                "Cannot determine",
                "Invalid use",
                "non-precise type",
            )
        )
    ]
    return " ".join((key or lines)[:3])


def diagnose(kernels: Mapping[str, Kernel], signatures: Mapping[str, tuple]) -> str | None:
    """Compile each user kernel alone to find the one Numba rejects.

    Returns a one-paragraph explanation naming the function, or ``None`` when
    every user kernel compiles on its own.
    """
    import numba

    for alias, kern in user_kernels(kernels).items():
        func = _py_func(kern.func)
        sig = signatures.get(alias)
        if sig is None:
            continue
        if kern.returns is not None:  # the return form takes all but the output argument
            sig = tuple(sig)[: kern.returns]
        try:
            numba.njit(func).compile(sig)
        except Exception as exc:  # numba raises many error classes
            detail = numba_reason(exc)
            return (
                f"{kernel_name(kern)} could not be compiled by Numba: {detail}. "
                "Kernels may use only numbers, NumPy arrays, 'math' and supported NumPy "
                "functions, and must not call plain Python functions or objects"
            )
    return None


# a NaN whose payload no arithmetic produces: marks output entries a kernel did not write
_UNWRITTEN = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), dtype=np.float64)[0]


def trial_call(
    kern: Kernel, args: tuple, out: np.ndarray, *, out_name: str, must_fill: bool
) -> None:
    """Call a user kernel once in plain Python and check the size of its result.

    Parameters
    ----------
    kern : Kernel
        In-place (``returns is None``: called as ``f(*args, out)``) or return
        form (called as ``f(*args)``; the result must have ``out.size`` values).
    args : tuple
        Arguments before the output (copies; the kernel may write into them).
    out : ndarray
        The output array, written in place.
    out_name : str
        How to name the output in messages (``"dx (n_states = 2)"``).
    must_fill : bool
        Whether an in-place kernel must write every element of ``out``.

    Raises
    ------
    KernelError
        When the kernel raises (an ``IndexError`` from a write past the end of
        an array included), returns a result of the wrong length, or leaves
        part of ``out`` unwritten when ``must_fill``.
    """
    import warnings

    func = _py_func(kern.func)
    who = kernel_name(kern)
    if must_fill and kern.returns is None:
        out[:] = _UNWRITTEN
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if kern.returns is None:
                res = func(*args, out)
            else:
                res = func(*args[: kern.returns])
    except IndexError as exc:
        raise KernelError(
            f"{who} indexed past the end of an array in a trial call at t = 0 "
            f"(its output {out_name} has {out.shape[0]} elements): "
            f"IndexError: {exc}"
        ) from exc
    except Exception as exc:
        raise KernelError(
            f"{who} raised {type(exc).__name__} in a trial call at t = 0: {exc}"
        ) from exc
    if kern.returns is not None:
        want = out.shape[0] if kern.size is None else int(kern.size)
        shape = (want,) + out.shape[1:]
        what = f"{want} values" if out.ndim == 1 else f"an array of shape {shape}"
        try:
            arr = np.asarray(res, dtype=np.float64)
        except (TypeError, ValueError):
            raise KernelError(
                f"{who} must return {what} ({out_name}), got {type(res).__name__}"
            ) from None
        if arr.shape != shape:
            got = "a scalar" if arr.ndim == 0 else f"an array of shape {arr.shape}"
            raise KernelError(f"{who} must return {what} ({out_name}), got {got}")
        out[:want] = arr
    elif must_fill:
        flat = out.reshape(-1).view(np.uint64)
        left = np.flatnonzero(flat == _UNWRITTEN.view(np.uint64))
        if left.size:
            at = [
                str(int(i)) if out.ndim == 1 else str(tuple(int(v) for v in i))
                for i in (left if out.ndim == 1 else zip(*np.unravel_index(left, out.shape)))
            ]
            raise KernelError(
                f"{who} did not write {out_name.split()[0]}"
                f"[{', '.join(at)}] (it must write all "
                f"{out.size} elements of {out_name})"
            )


def runtime_error(kernels: Mapping[str, Kernel], exc: Exception, where: str) -> KernelError:
    """A :class:`l1coord.errors.KernelError` for ``exc``, raised by compiled code ``where``.

    ``where`` reads like ``"between t = 0 and 1 s"``; the error names the user kernel (or
    the user kernels that may have raised it).
    """
    users = [kernel_name(k) for k in user_kernels(kernels).values()]
    if len(users) == 1:
        who = users[0]
    elif users:
        who = "one of the kernels " + ", ".join(users)
    else:
        who = "a kernel of the loop"
    if isinstance(exc, KernelError):
        return KernelError(f"{exc} ({where})")
    return KernelError(f"{who} raised {type(exc).__name__} {where}: {exc}")
