"""The one source of the fixed-step plant integrators of the compiled loops.

:func:`stepper_source` writes the ``def`` of one step of a method on
``x' = f(t, x, u, p)`` with ``u`` held, calling the derivative kernel by its
alias; the loops bind it as a kernel (:class:`~l1coord.sim.codegen.Kernel`
``source``, with the derivative in ``uses``).  The single-plant loop steps its
plant with it, and the chapter-5 framework steps each agent with it, so both
loops integrate with the same arithmetic.

The generated step is ``name(t, x, u, p, h, d1, d2, d3, d4, xt)``: ``x`` is
advanced in place; ``d1 .. d4`` (stage derivatives) and ``xt`` (the stage state)
are scratch arrays of ``n`` entries (Euler uses ``d1``, the exact step ``xt``).

RK4 runs its four stages as a loop with one call of the derivative, so the
derivative's code (inlined into the loop) is compiled once, not once per stage;
the stage states and the final combination are the classical ones, operation for
operation.
"""

from __future__ import annotations

from ..errors import ValidationError, describe

__all__ = ["STEPPER_NAMES", "stepper_source"]

STEPPER_NAMES = ("rk4", "euler", "exact")

_BODIES = {
    "rk4": """
    for s in range(4):  # one call site of the derivative: its code is compiled once
        if s == 0:
            ts, xs, ds = t, x, d1
        elif s == 1:
            ts, xs, ds = t + 0.5 * h, xt, d2
        elif s == 2:
            ts, xs, ds = t + 0.5 * h, xt, d3
        else:
            ts, xs, ds = t + h, xt, d4
        {f}(ts, xs, u, p, ds)
        if s < 3:
            c = h if s == 2 else 0.5 * h
            for i in range({n}):
                xt[i] = x[i] + c * ds[i]
    for i in range({n}):
        x[i] += h / 6.0 * (d1[i] + 2.0 * d2[i] + 2.0 * d3[i] + d4[i])
""",
    "euler": """
    {f}(t, x, u, p, d1)
    for i in range({n}):
        x[i] += h * d1[i]
""",
    "exact": """
    {f}(t, x, u, p, h, xt)
    for i in range({n}):
        x[i] = xt[i]
""",
}


def stepper_source(method: str, name: str, f: str, n_states: int) -> str:
    """Source of ``name(t, x, u, p, h, d1, d2, d3, d4, xt)``: one step of ``method``
    calling the kernel ``f``.

    Parameters
    ----------
    method : {"rk4", "euler", "exact"}
        Classical RK4 or explicit Euler on ``f(t, x, u, p, dx)``, or an exact
        discretisation ``f(t, x, u, p, h, xnew)``.
    name : str
        Name of the generated function.
    f : str
        Alias of the derivative (or exact-step) kernel.
    n_states : int
        Size of ``x``, written as a constant so Numba can unroll the loops.
    """
    if method not in _BODIES:
        raise ValidationError(describe("method", f"one of {list(STEPPER_NAMES)}", method))
    body = _BODIES[method].format(f=f, n=int(n_states))
    return f"def {name}(t, x, u, p, h, d1, d2, d3, d4, xt):{body}"
