"""The cache key of a kernel: its code and everything that code reaches.

Numba compiles a function together with the values of the globals it reads
(they are frozen into the machine code) and with every ``numba.njit`` function
it calls.  :func:`dependency_digest` hashes exactly that, transitively:

* a function of user code (any module outside the installed packages and the
  standard library, ``__main__`` included): its bytecode, constants and default
  values, and each global or closure variable it loads (with the attribute chain
  that follows when it is a module), recursively;
* a ``numba.njit`` dispatcher: its options and its Python function;
* values: numbers, strings, bytes, ``None``, tuples of values, NumPy arrays,
  scalars and dtypes (dtype, shape and bytes), enum members;
* functions, classes and modules of installed packages and the standard library:
  their qualified name and the version of their distribution (the Python
  version for the standard library); of l1coord itself: their qualified name
  (the loop key holds a digest of every l1coord source file).

Any other object that a kernel reads as a global cannot be keyed; the kernel
is refused with a :class:`~l1coord.errors.CompilationError` naming the global.

Numba freezes a global's value when a function is first compiled in a process.
A ``numba.njit`` helper whose dependencies change after its first compile in a
process would carry the old values into a new loop, so that is refused too.

Numba's cache names the module of every function compiled into a loop, and
imports it by that name when it loads the loop in a later process.
:func:`dependency_key` also lists the functions a kernel reaches whose module
cannot be imported by name (one made at run time with ``types.ModuleType`` and
never entered in ``sys.modules``, for one); a loop that calls them is compiled
without Numba's cache.
"""

from __future__ import annotations

import builtins
import dis
import enum
import functools
import hashlib
import importlib.metadata
import os
import site
import sys
import sysconfig
import types

import numpy as np

from ..errors import CompilationError

__all__ = ["dependency_digest", "dependency_key", "is_library_function"]

# digest of each njit helper's dependencies when this process first keyed it
_HELPER_DIGESTS: dict[int, tuple[object, str]] = {}


@functools.lru_cache(maxsize=1)
def _installed_roots() -> tuple[str, ...]:
    roots = set()
    paths = sysconfig.get_paths()
    for key in ("stdlib", "platstdlib", "purelib", "platlib"):
        if paths.get(key):
            roots.add(os.path.realpath(paths[key]))
    try:
        roots.update(os.path.realpath(p) for p in site.getsitepackages())
    except AttributeError:  # some embedded interpreters
        pass
    user_site = getattr(site, "getusersitepackages", lambda: None)()
    if user_site:
        roots.add(os.path.realpath(user_site))
    return tuple(sorted(r.rstrip(os.sep) + os.sep for r in roots))


@functools.lru_cache(maxsize=1)
def _stdlib_roots() -> tuple[str, ...]:
    paths = sysconfig.get_paths()
    return tuple(
        os.path.realpath(paths[k]).rstrip(os.sep) + os.sep
        for k in ("stdlib", "platstdlib")
        if paths.get(k)
    )


@functools.lru_cache(maxsize=1)
def _distributions() -> dict:
    try:
        return importlib.metadata.packages_distributions()
    except Exception:  # noqa: BLE001 -- broken metadata of some unrelated distribution
        return {}


@functools.lru_cache(maxsize=512)
def _installed_version(modname: str) -> str | None:
    """``"name==version"`` for a module of an installed package or the stdlib, else None."""
    top = modname.split(".")[0]
    module = sys.modules.get(modname) or sys.modules.get(top)
    path = getattr(module, "__file__", None) if module is not None else None
    if not path:  # built into the interpreter, or a module made at run time (user code)
        if top in sys.builtin_module_names or (
            module is not None
            and getattr(module, "__spec__", None) is not None
            and getattr(module.__spec__, "origin", None) in ("built-in", "frozen")
        ):
            return f"python=={sys.version}"
        return None
    path = os.path.realpath(path)
    if not path.startswith(_installed_roots()):
        return None
    if path.startswith(_stdlib_roots()) and "site-packages" not in path:
        return f"python=={sys.version}"
    dists = _distributions().get(top, [])
    versions = []
    for dist in sorted(set(dists)):
        try:
            versions.append(f"{dist}=={importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            pass
    if not versions:
        top_mod = sys.modules.get(top)
        versions.append(f"{top}=={getattr(top_mod, '__version__', 'unknown')}")
    return ",".join(versions)


def _is_library(modname: str) -> bool:
    return modname == "l1coord" or modname.startswith("l1coord.")


def is_library_function(func) -> bool:
    """True for a function defined in l1coord itself."""
    return _is_library(getattr(func, "__module__", None) or "")


def _const_repr(value) -> str:
    if isinstance(value, types.CodeType):
        return "<code>"
    if isinstance(value, tuple):
        return "(" + ",".join(_const_repr(v) for v in value) + ")"
    if isinstance(value, frozenset):  # set iteration order is not stable across processes
        return "frozenset(" + ",".join(sorted(_const_repr(v) for v in value)) + ")"
    return f"{type(value).__name__}:{value!r}"


class _Walker:
    """One digest of one kernel; ``owner`` names the kernel in messages."""

    def __init__(self, owner: str):
        self.owner = owner
        self.memo: dict[int, str] = {}
        self.active: set[int] = set()
        #: names of the reached functions whose module cannot be imported by name
        self.unloadable: list[str] = []

    def reached(self, name: str, func) -> None:
        """Note a function reached through a global when a later process could not
        import its module by name (Numba's cache imports it to load the loop)."""
        mod = getattr(func, "__module__", None)
        if (not mod or mod not in sys.modules) and name not in self.unloadable:
            self.unloadable.append(name)

    # -- values ----------------------------------------------------------------------
    def value(self, name: str, value, attrs: tuple = ()) -> str:
        """Key of the global ``name`` holding ``value`` (``attrs``: attribute chain read)."""
        if isinstance(value, types.ModuleType):
            return self.module(name, value, attrs)
        if value is None or isinstance(value, (bool, int, float, complex, str, bytes)):
            return f"{type(value).__name__}:{value!r}"
        if isinstance(value, np.ndarray):
            if value.dtype.hasobject:
                self.refuse(name, value)
            data = np.ascontiguousarray(value)
            digest = hashlib.sha256(data.view(np.uint8).reshape(-1)).hexdigest()
            return f"ndarray:{value.dtype.str}:{value.shape}:{digest}"
        if isinstance(value, np.generic):
            return f"npscalar:{value.dtype.str}:{value.tobytes().hex()}"
        if isinstance(value, np.dtype):
            return f"dtype:{value.str}"
        if isinstance(value, tuple):
            parts = ",".join(self.value(f"{name}[{i}]", v) for i, v in enumerate(value))
            return f"tuple:{type(value).__qualname__}:({parts})"
        if isinstance(value, enum.Enum):
            cls = type(value)
            return f"enum:{cls.__module__}.{cls.__qualname__}.{value.name}:" + self.value(
                f"{name}.value", value.value
            )
        if hasattr(value, "py_func") and hasattr(value, "targetoptions"):
            self.reached(name, value.py_func)
            return self.dispatcher(name, value)
        if isinstance(value, types.FunctionType):
            self.reached(name, value)
            return self.function(value)
        if isinstance(value, (types.BuiltinFunctionType, np.ufunc, type)):
            mod = getattr(value, "__module__", None) or "builtins"
            qual = getattr(value, "__qualname__", None) or getattr(value, "__name__", "")
            if _is_library(mod):
                return f"lib:{mod}.{qual}"
            ver = _installed_version(mod)
            if ver is not None or isinstance(value, (types.BuiltinFunctionType, np.ufunc)):
                return f"ext:{mod}.{qual}:{ver}"
            return f"class:{mod}.{qual}"  # a user's class (e.g. an exception it raises)
        mod = type(value).__module__
        if mod.startswith("numba.") and hasattr(value, "key"):  # numba types
            return f"numbatype:{value!r}"
        # functions of installed packages that are not plain functions (NumPy's array
        # function dispatchers, numba's extending API, ...): by name and version
        own = getattr(value, "__module__", None)
        qual = getattr(value, "__qualname__", None) or getattr(value, "__name__", None)
        if isinstance(own, str) and isinstance(qual, str) and callable(value):
            if _is_library(own):
                return f"lib:{own}.{qual}"
            ver = _installed_version(own)
            if ver is not None:
                return f"ext:{own}.{qual}:{ver}"
        self.refuse(name, value)

    def refuse(self, name: str, value) -> None:
        raise CompilationError(
            f"{self.owner} reads the global {name!r}, a {type(value).__name__}, whose value "
            "cannot be part of the compiled loop's cache key; pass it in the parameter "
            "vector p, or make it a number, a tuple, a NumPy array or a numba.njit function"
        )

    def module(self, name: str, mod: types.ModuleType, attrs: tuple) -> str:
        modname = mod.__name__
        if _is_library(modname):
            return f"libmod:{modname}"
        ver = _installed_version(modname)
        if ver is not None:
            return f"extmod:{modname}:{ver}"
        if not attrs:
            return f"usermod:{modname}"
        head, rest = attrs[0], attrs[1:]
        if not hasattr(mod, head):
            return f"usermod:{modname}.{head}:missing"
        return f"usermod:{modname}.{head}=" + self.value(f"{name}.{head}", getattr(mod, head), rest)

    # -- functions -------------------------------------------------------------------
    def dispatcher(self, name: str, disp) -> str:
        opts = sorted((k, repr(v)) for k, v in disp.targetoptions.items())
        inner = self.function(disp.py_func)
        key = f"njit:{type(disp).__name__}:{opts}:{inner}"
        if not is_library_function(disp.py_func):
            seen = _HELPER_DIGESTS.get(id(disp))
            compiled = bool(getattr(disp, "signatures", None))
            if seen is not None and seen[0] is disp and seen[1] != inner and compiled:
                raise CompilationError(
                    f"{self.owner} calls the numba.njit function {name!r}, whose code or "
                    "globals changed after Numba compiled it in this process (Numba freezes "
                    "global values at the first compile); restart Python to use the new "
                    "values, or pass them in the parameter vector p"
                )
            if seen is None or not compiled:
                _HELPER_DIGESTS[id(disp)] = (disp, inner)
        return key

    def function(self, func: types.FunctionType) -> str:
        mod = getattr(func, "__module__", None) or ""
        qual = getattr(func, "__qualname__", func.__name__)
        if _is_library(mod):
            return f"libfunc:{mod}.{qual}"
        ver = _installed_version(mod) if mod else None
        if ver is not None:
            return f"extfunc:{mod}.{qual}:{ver}"
        ident = id(func)
        if ident in self.memo:
            return self.memo[ident]
        if ident in self.active:  # recursion
            return f"recursive:{qual}"
        self.active.add(ident)
        try:
            h = hashlib.sha256()
            h.update(f"func:{qual}".encode())
            cells = {}
            for var, cell in zip(func.__code__.co_freevars, func.__closure__ or ()):
                try:
                    cells[var] = cell.cell_contents
                except ValueError:  # not yet assigned
                    pass
            self.code(h, func.__code__, func.__globals__, cells)
            for i, d in enumerate(func.__defaults__ or ()):
                h.update(self.value(f"{qual} default {i}", d).encode())
            for k, d in sorted((func.__kwdefaults__ or {}).items()):
                h.update(self.value(f"{qual} default {k}", d).encode())
            digest = h.hexdigest()
        finally:
            self.active.discard(ident)
        self.memo[ident] = digest
        return digest

    def code(self, h, code: types.CodeType, globs: dict, cells: dict | None = None) -> None:
        h.update(
            repr(
                (
                    code.co_argcount,
                    code.co_posonlyargcount,
                    code.co_kwonlyargcount,
                    code.co_flags,
                    code.co_names,
                    code.co_varnames,
                    code.co_freevars,
                    code.co_cellvars,
                )
            ).encode()
        )
        h.update(code.co_code)
        h.update(getattr(code, "co_exceptiontable", b""))
        h.update(_const_repr(code.co_consts).encode())
        instrs = list(dis.get_instructions(code))
        cells = cells or {}
        for i, ins in enumerate(instrs):
            closure = ins.opname in ("LOAD_DEREF", "LOAD_CLASSDEREF")
            if ins.opname not in ("LOAD_GLOBAL", "LOAD_NAME") and not closure:
                continue
            name = ins.argval
            if closure and name not in cells:
                h.update(f"cell:{name}:unset".encode())
                continue
            attrs = []
            for nxt in instrs[i + 1 :]:
                if nxt.opname not in ("LOAD_ATTR", "LOAD_METHOD"):
                    break
                attrs.append(nxt.argval)
            if closure:
                key = self.value(name, cells[name], tuple(attrs))
            elif name in globs:
                key = self.value(name, globs[name], tuple(attrs))
            elif hasattr(builtins, name):
                key = f"builtin:{name}"
            else:
                key = "missing"
            h.update(f"global:{name}={key}".encode())
        for const in code.co_consts:
            if isinstance(const, types.CodeType):
                self.code(h, const, globs)


def dependency_digest(func, owner: str) -> str:
    """SHA-256 of ``func``'s code and of everything it reaches (see the module docstring).

    The digest of :func:`dependency_key`.
    """
    return dependency_key(func, owner)[0]


def dependency_key(func, owner: str) -> tuple[str, tuple[str, ...]]:
    """SHA-256 of ``func``'s code and of everything it reaches (see the module
    docstring), and the names of the functions it reaches through globals whose
    module a later process could not import by name.

    Parameters
    ----------
    func : callable
        A Python function or a ``numba.njit`` dispatcher.
    owner : str
        How to name the kernel in an error (``"plant function 'f'"``).

    Raises
    ------
    CompilationError
        When a global that ``func`` reads cannot be keyed.
    """
    walker = _Walker(owner)
    func = getattr(func, "py_func", func)
    if isinstance(func, types.FunctionType):
        digest = walker.function(func)
    else:
        digest = walker.value(getattr(func, "__name__", "kernel"), func)
    return digest, tuple(walker.unloadable)
