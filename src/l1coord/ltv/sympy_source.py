"""Kernel source of an LTV plant generated from its SymPy expressions.

The derivative ``x' = A(t) x + B(t) u + s d(t)`` of a ``from_sympy``
:class:`~l1coord.ltv.plant.LTVPlant` is printed element by element into ``dx``
(:func:`sympy.printing.pycode`, ``math`` module, common subexpressions shared).
Every number in the expressions except exponents is *lifted* into the parameter
vector, so plants that differ only in their coefficients share one compiled loop.
"""

from __future__ import annotations

import numpy as np
import sympy
from sympy.printing.pycode import pycode

from .plant import SymbolicDerivatives

__all__ = ["lift_numbers", "sympy_source"]


def lift_numbers(expr: sympy.Expr, values: list[float]) -> sympy.Expr:
    """Replace every number of ``expr`` (except exponents) by a symbol ``c<k>``."""
    if expr.is_Number:
        sym = sympy.Symbol(f"c{len(values)}")
        values.append(float(expr))
        return sym
    if expr.is_Pow:
        return sympy.Pow(lift_numbers(expr.base, values), expr.exp, evaluate=False)
    if not expr.args:
        return expr
    args = [lift_numbers(a, values) for a in expr.args]
    try:
        return expr.func(*args, evaluate=False)
    except TypeError:
        return expr.func(*args)


def sympy_source(sym: SymbolicDerivatives) -> tuple[str, np.ndarray]:
    """Kernel source ``f(t, x, u, p, dx)`` and its lifted constants (``p[1:]``)."""
    t = sympy.Symbol("t")
    A = sym.A.xreplace({sym.t: t})
    B = sym.B.xreplace({sym.t: t})
    d = None if sym.d is None else sym.d.xreplace({sym.t: t})
    n, m = B.shape
    values: list[float] = []
    entries, where = [], []
    for i in range(n):
        for j in range(n):
            if A[i, j] != 0:
                entries.append(lift_numbers(A[i, j], values))
                where.append((i, f"x[{j}]"))
        for j in range(m):
            if B[i, j] != 0:
                entries.append(lift_numbers(B[i, j], values))
                where.append((i, f"u[{j}]"))
        if d is not None and d[i] != 0:
            entries.append(lift_numbers(d[i], values))
            where.append((i, "s"))
    subs, reduced = sympy.cse(entries, symbols=sympy.numbered_symbols("w"), optimizations=None)
    lines = ["def ltv_sympy_derivative(t, x, u, p, dx):", "    s = p[0]"]
    lines += [f"    c{k} = p[{k + 1}]" for k in range(len(values))]
    lines += [f"    {name} = {pycode(val)}" for name, val in subs]
    terms: list[list[str]] = [[] for _ in range(n)]
    for (i, factor), e in zip(where, reduced):
        terms[i].append(f"({pycode(e)}) * {factor}")
    for i in range(n):
        lines.append(f"    dx[{i}] = " + (" + ".join(terms[i]) if terms[i] else "0.0"))
    return "\n".join(lines) + "\n", np.asarray(values, dtype=np.float64)
