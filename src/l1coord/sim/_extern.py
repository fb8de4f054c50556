"""Calls from compiled code to a function compiled in another module, without compiling
that function again.

When compiled code calls a ``numba.njit`` function, Numba links the callee's whole
machine-level module into the caller's and optimises and generates code for the result
once more.  A framework loop calls the ideal network's steps, which call the neighbour
search: linked, every loop would compile the network and the search again, most of a
first run's compile time.  :func:`external` binds a compiled function so that callers call
its machine code where it already is: the call is declared under a name of its own,
and that name is given the address of the callee's code in this process (as Numba's
own run-time helpers are) before the caller's code is loaded, whether the caller was
just compiled or loaded from Numba's cache.

The callee is compiled, or loaded from its own cache, for the argument types of each
call; its errors reach the caller as from any compiled call.  Plain Python (and
``NUMBA_DISABLE_JIT``) calls the callee itself.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import pathlib
import sys

__all__ = ["external", "SOURCE_KEY"]

#: A digest of this module's source.  A caller's machine code depends on how this module
#: declares the call, which the caller's own source does not show: generated modules that
#: bind a function with :func:`external` carry this key in their text, so their names,
#: and with them Numba's cache entries, change with it.
SOURCE_KEY = hashlib.sha1(pathlib.Path(__file__).read_bytes()).hexdigest()[:16]


def _symbol(modname: str, funcname: str, argtypes: tuple) -> str:
    # a name stable across processes for one callee and argument types
    key = f"{modname}.{funcname}{tuple(str(a) for a in argtypes)}"
    return "l1coord_extern_" + hashlib.sha1(key.encode()).hexdigest()


def _resolve(disp, argtypes: tuple):
    """Compile (or load) ``disp`` for ``argtypes`` and give its machine code's address to
    the call's name.  Returns the compile result and the name."""
    import llvmlite.binding as ll

    disp.compile(argtypes)
    cres = disp.overloads[argtypes]
    address = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    py = disp.py_func
    name = _symbol(py.__module__, py.__name__, argtypes)
    ll.add_symbol(name, address)
    return cres, name


def _reload(modname: str, funcname: str, argtypes: tuple, load=None) -> None:
    """Run by Numba before it loads a caller's code from its cache: resolve the call
    (``load()``, when given, returns the callee, building its module if need be)."""
    if load is not None:
        disp = load()
    else:
        disp = getattr(sys.modules.get(modname), funcname, None)
    if disp is None:
        from ..errors import CompilationError

        raise CompilationError(
            f"compiled code calls {funcname!r} of the loop module {modname!r}, which this "
            "process has not built; build loops with l1coord.sim.codegen.compile_loop"
        )
    _resolve(disp, argtypes)


def external(disp, load=None):
    """``disp`` (a ``numba.njit`` dispatcher) as a function that compiled code calls
    without compiling ``disp`` into itself (module docstring).

    The callee must be defined under its own name in a module that is in ``sys.modules``
    whenever a caller's code is loaded (``_reload`` finds it there by that name), unless
    ``load`` is given: a picklable function without arguments that returns the callee
    (a module-level function, or a ``functools.partial`` of one), which ``_reload``
    calls instead.  The returned function's ``__wrapped__`` is ``disp``.  A plain
    function (Numba's JIT disabled) is returned as it is.
    """
    from numba.core import cgutils
    from numba.extending import intrinsic, overload

    py = getattr(disp, "py_func", None)
    if py is None:  # NUMBA_DISABLE_JIT: a plain function, called as it is
        return disp
    modname, funcname = py.__module__, py.__name__
    names = list(inspect.signature(py).parameters)

    def typer(typingctx, argtypes):
        argtypes = tuple(argtypes)
        cres, name = _resolve(disp, argtypes)
        sig = cres.signature.return_type(*argtypes)

        def codegen(context, builder, sig, args):
            fnty = context.call_conv.get_function_type(sig.return_type, sig.args)
            fn = cgutils.get_or_insert_function(builder.module, fnty, name)
            status, res = context.call_conv.call_function(
                builder, fn, sig.return_type, sig.args, args
            )
            with cgutils.if_unlikely(builder, status.is_error):
                context.call_conv.return_status_propagate(builder, status)
            reload = functools.partial(_reload, modname, funcname, argtypes, load)
            context.active_code_library._reload_init.add(reload)
            return res

        return sig, codegen

    params = ", ".join(names)
    # The compiled call is inlined into its caller.  Were it a function of its own, a
    # caller's code would hold it as a definition that the machine-code linker merges
    # with any other of its name (a cached caller would call another caller's callee):
    # each callee's has a name of its own (the same in every process) in any case
    impl = _symbol(modname, funcname, ())
    scope = {"typer": typer, "disp": disp, "__name__": __name__}
    exec(  # noqa: S102 - the callee's own parameter names: Numba needs a fixed arity
        f"def call(typingctx, {params}):\n    return typer(typingctx, ({params},))\n"
        f"def {funcname}({params}):\n    return disp({params})\n"
        f"def typing({params}):\n    return {impl}\n"
        f"def {impl}({params}):\n    return compiled({params})\n",
        scope,
    )
    scope["compiled"] = intrinsic(scope["call"])
    stub = scope[funcname]
    stub.__doc__ = py.__doc__
    stub.__wrapped__ = disp  # the function it calls (functools.wraps' convention)
    overload(stub, prefer_literal=False, inline="always")(scope["typing"])
    return stub
