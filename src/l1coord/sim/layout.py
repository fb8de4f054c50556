"""Declarative layouts of a controller's parameter and state arrays.

A controller of the engine (docs/kernels.md) keeps its parameters in one flat
array ``pc`` (``pack(h)``) and its state in one flat array ``cs``.  A
:class:`Layout` declares both once, by block name and shape; the shapes are
written in the controller's *structural sizes* (``"m"``, ``("m", "nf")``,
``"max(4 * m, nf)"``).  Bound to the sizes of one design (:meth:`Layout.bind`),
it

* packs the parameter array from named values, checking every shape
  (:meth:`BoundLayout.pack`);
* gives the kernels their sizes and offsets as compile-time constants
  (:meth:`BoundLayout.kernels`): the sizes by their names, the offset of the
  parameter block ``ad`` as ``o_ad`` and of the state block ``yhat`` as
  ``s_yhat``;
* produces ``state_layout()`` for the recorded state blocks
  (:meth:`BoundLayout.state_layout`).

A kernel names the constants it needs in its first statement::

    def of_sample(t, y, ref, pc, cs):
        m, dg, o_ks, s_yhat, s_sigma_hat, s_work = layout_constants()
        ...

The specialisation of :class:`~l1coord.sim.codegen.Kernel` (``constants=``)
replaces that statement by one literal assignment per name, so Numba sees
plain integers and can unroll loops over them; :meth:`BoundLayout.kernels`
refuses a kernel that names a constant the layout does not define.  The call
itself never runs in a loop; :meth:`BoundLayout.specialised` gives the
specialised plain-Python function, to call a kernel outside a loop.
"""

from __future__ import annotations

import ast
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import CompilationError, ParameterTypeError, ShapeError, describe
from .codegen import (
    Kernel,
    _function_source,
    _original_globals,
    _specialised_source,
    controller_kernels,
)

__all__ = ["Layout", "BoundLayout", "layout_constants"]

Shape = int | str | tuple


def layout_constants():
    """Placeholder of a kernel's first statement; replaced by the layout's constants.

    Raises
    ------
    CompilationError
        Always: a kernel that reaches this call was not specialised by its
        layout (use :meth:`BoundLayout.kernels` or :meth:`BoundLayout.specialised`).
    """
    raise CompilationError(
        "a controller kernel was called without its layout constants; build it with "
        "BoundLayout.kernels() or BoundLayout.specialised()"
    )


_EVAL_GLOBALS = {"__builtins__": {}, "max": max, "min": min}


def _dims(shape: Shape) -> tuple:
    if isinstance(shape, (int, str)):
        return (shape,)
    if isinstance(shape, tuple):
        return shape
    raise ParameterTypeError(describe("shape", "an int, a size expression or a tuple", shape))


def _eval_dim(dim, sizes: Mapping[str, int], block: str) -> int:
    if isinstance(dim, (int, np.integer)) and not isinstance(dim, bool):
        value = int(dim)
    elif isinstance(dim, str):
        try:
            value = eval(dim, _EVAL_GLOBALS, dict(sizes))  # noqa: S307 - library-declared shapes
        except NameError as exc:
            raise ParameterTypeError(
                describe(f"shape of block {block!r}", "an expression in the sizes", dim)
            ) from exc
        value = int(value)
    else:
        raise ParameterTypeError(describe(f"shape of block {block!r}", "int or str", dim))
    if value < 0:
        raise ShapeError(describe(f"shape of block {block!r}", "non-negative sizes", value))
    return value


@dataclass(frozen=True)
class Layout:
    """The parameter and state blocks of one controller, by name and shape.

    Parameters
    ----------
    name : str
        The controller, for messages (``"L1 output feedback"``).
    sizes : tuple of str
        Names of the structural integers (sizes and structural flags) that the
        shapes and the kernels use.  They are compile-time constants: a design
        with other sizes is another compiled loop.
    params : sequence of (str, shape)
        Parameter blocks in the order of ``pc``.  A shape is ``()`` (a scalar),
        an int, a size expression (``"m * nr"``) or a tuple of these (a matrix,
        stored row-major).
    state : sequence of (str, shape), (str, shape, dim) or (str, shape, dim, label)
        State blocks in the order of ``cs``.  ``dim`` names the dimension of a
        recorded block in results (``"output"``); a block without ``dim`` (or
        with ``None``) is scratch and is not recorded.  ``label`` is the name of
        the recorded signal when it is not the block's name.
    """

    name: str
    sizes: tuple[str, ...]
    params: tuple
    state: tuple

    def __post_init__(self):
        object.__setattr__(self, "sizes", tuple(self.sizes))
        object.__setattr__(self, "params", tuple((b[0], b[1]) for b in self.params))
        state = tuple(
            (b[0], b[1], b[2] if len(b) > 2 else None, b[3] if len(b) > 3 else b[0])
            for b in self.state
        )
        object.__setattr__(self, "state", state)
        seen = set(self.sizes)
        for prefix, blocks in (("o_", self.params), ("s_", self.state)):
            for b in blocks:
                if not isinstance(b[0], str) or not b[0].isidentifier():
                    raise ParameterTypeError(describe("block name", "an identifier", b[0]))
                key = prefix + b[0]
                if key in seen:
                    raise ParameterTypeError(describe("block name", "a unique name", b[0]))
                seen.add(key)

    def bind(self, sizes: Mapping[str, int]) -> BoundLayout:
        """The layout of one design: every size (name -> integer) given."""
        if not isinstance(sizes, Mapping):
            raise ParameterTypeError(
                describe("sizes", "a mapping of size names to integers", sizes)
            )
        missing = [k for k in self.sizes if k not in sizes]
        extra = [k for k in sizes if k not in self.sizes]
        if missing or extra:
            raise ParameterTypeError(
                describe(f"sizes of the {self.name} layout", f"exactly {self.sizes}", sizes)
            )
        values = {}
        for k in self.sizes:
            v = sizes[k]
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ParameterTypeError(describe(f"size {k!r}", "an integer", v))
            values[k] = int(v)
        return BoundLayout(self, values)


@dataclass(frozen=True, eq=False)
class BoundLayout:
    """A :class:`Layout` bound to the sizes of one design (from :meth:`Layout.bind`)."""

    layout: Layout
    sizes: dict

    def __post_init__(self):
        sz = self.sizes
        shapes, offsets, spans, o = {}, {}, {}, 0
        for name, shape in self.layout.params:
            dims = tuple(_eval_dim(d, sz, name) for d in _dims(shape))
            shapes[name] = dims
            offsets[name] = o
            o += math.prod(dims)
        object.__setattr__(self, "_shapes", shapes)
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "n_params", o)
        o = 0
        labels = {}
        for name, shape, dim, label in self.layout.state:
            size = math.prod(_eval_dim(d, sz, name) for d in _dims(shape))
            spans[name] = (o, o + size, dim)
            labels[name] = label
            o += size
        object.__setattr__(self, "_labels", labels)
        object.__setattr__(self, "_spans", spans)
        object.__setattr__(self, "n_state", o)

    @property
    def constants(self) -> dict[str, int]:
        """Sizes by name, ``o_<block>`` for parameter and ``s_<block>`` for state offsets."""
        out = dict(self.sizes)
        out.update({f"o_{k}": v for k, v in self._offsets.items()})
        out.update({f"s_{k}": v[0] for k, v in self._spans.items()})
        return out

    def param_slice(self, name: str) -> slice:
        """Where the parameter block ``name`` lies in ``pc``."""
        o = self._offsets[name]
        return slice(o, o + math.prod(self._shapes[name]))

    def param_shape(self, name: str) -> tuple[int, ...]:
        """The shape of the parameter block ``name`` (``pc[param_slice(name)]`` reshaped)."""
        return self._shapes[name]

    def state_slice(self, name: str) -> slice:
        """Where the state block ``name`` lies in ``cs``."""
        a, b, _ = self._spans[name]
        return slice(a, b)

    def state_layout(self) -> dict[str, tuple[int, int, str]]:
        """Recorded state blocks of non-zero size: label -> (start, stop, dimension name)."""
        return {
            self._labels[k]: (a, b, dim)
            for k, (a, b, dim) in self._spans.items()
            if dim is not None and b > a
        }

    def pack(self, values: Mapping[str, object]) -> np.ndarray:
        """The parameter array ``pc`` from one value per parameter block (name -> value).

        Raises
        ------
        ParameterTypeError
            When a block is missing or unknown.
        ShapeError
            When a value's shape is not its block's (a scalar block takes a
            number, a vector block a 1-D array, a matrix block a 2-D array).
        """
        if not isinstance(values, Mapping):
            raise ParameterTypeError(
                describe("values", "a mapping of block names to values", values)
            )
        names = [b[0] for b in self.layout.params]
        missing = [k for k in names if k not in values]
        extra = [k for k in values if k not in self._offsets]
        if missing or extra:
            raise ParameterTypeError(
                describe(
                    f"parameters of the {self.layout.name} layout",
                    f"exactly the blocks {tuple(names)}",
                    f"missing {missing}, unknown {extra}",
                )
            )
        pc = np.empty(self.n_params, dtype=np.float64)
        for k in names:
            arr = np.asarray(values[k], dtype=np.float64)
            if arr.shape != self._shapes[k]:
                raise ShapeError(
                    describe(
                        f"{self.layout.name} parameter {k!r}",
                        f"shape {self._shapes[k]}",
                        arr.shape,
                    )
                )
            pc[self.param_slice(k)] = arr.ravel()
        return pc

    def kernels(
        self,
        init: Callable,
        sample: Callable,
        control: Callable,
        advance: Callable,
        *,
        name: str | None = None,
        uses: tuple[str, ...] = (),
    ) -> dict[str, Kernel]:
        """The four controller kernels (``ctrl_init``, ...), specialised to the constants and
        calling the kernels ``uses`` by alias (:class:`~l1coord.sim.codegen.Kernel`).

        Raises
        ------
        CompilationError
            When a kernel's first statement names a constant the layout does not define.
        """
        for func in (init, sample, control, advance):
            self._check(func)
        return controller_kernels(
            init,
            sample,
            control,
            advance,
            constants=self.constants,
            name=name or self.layout.name,
            uses=uses,
        )

    def specialised(self, func: Callable) -> Callable:
        """``func`` with its ``layout_constants()`` statement replaced by the constants,
        as a plain Python function (to call a kernel outside a compiled loop)."""
        self._check(func)
        func = getattr(func, "py_func", func)
        src = _specialised_source(func, func.__name__, self.constants, self.layout.name)
        ns = dict(_original_globals(func))
        exec(compile(src, f"<{self.layout.name} {func.__name__}>", "exec"), ns)  # noqa: S102
        return ns[func.__name__]

    def _check(self, func: Callable) -> None:
        func = getattr(func, "py_func", func)
        tree = _parsed(_function_source(func, self.layout.name))
        consts = self.constants
        for stmt in tree.body[0].body:
            call = stmt.value if isinstance(stmt, ast.Assign) else None
            if not (
                isinstance(call, ast.Call)
                and isinstance(call.func, ast.Name)
                and call.func.id == "layout_constants"
            ):
                continue
            tgt = stmt.targets[0]
            elts = tgt.elts if isinstance(tgt, (ast.Tuple, ast.List)) else [tgt]
            unknown = [e.id for e in elts if isinstance(e, ast.Name) and e.id not in consts]
            if unknown or len(stmt.targets) != 1:
                raise CompilationError(
                    f"{self.layout.name} kernel {func.__name__!r} reads {unknown}, which its "
                    f"layout does not define (it defines {sorted(consts)})"
                )


@functools.lru_cache(maxsize=256)
def _parsed(source: str) -> ast.Module:
    # the syntax tree of a kernel's source, parsed once (read only: never modified)
    return ast.parse(source)
