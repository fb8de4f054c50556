"""What a cooperative law is to the compiled loops, and laws of your own.

A cooperative law (dissertation ch. 5) gives every ideal agent its control
``u_i = u_i(t, q, p)`` from the ideal states of the agents it listens to.  The
ideal-network integrator (:func:`l1coord.cooperative.simulate_ideal`) and the
chapter-5 framework (:func:`l1coord.framework.simulate_framework`) bind the
law's kernel into their generated module under the alias ``law_accel``, so a
loop compiles only the law it runs, and a law of your own runs there exactly
as a built-in one does.

The kernel (one signature for every law)::

    status = law_accel(t, q, p, prm, indptr, indices, weights, leader, out)

``q, p, out`` of shape ``(N, dim)``; ``prm`` the law's :meth:`~CooperativeLaw.pack`;
CSR ``(indptr, indices, weights)``: row ``i`` lists the agents ``i`` listens to
(the graph of the topology, or the disk graph of radius ``proximity_radius``
recomputed at every evaluation); ``leader = [q_r, p_r, a_r]``.  The kernel
writes ``u`` into ``out`` and returns ``-1``, or the index of an agent found in
collision (the run then stops with status ``collision``).
"""

from __future__ import annotations

import abc
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validate import as_array, positive
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..graphs import ProximityTopology
from ..sim.codegen import Kernel

__all__ = ["CooperativeLaw", "UserLaw", "library_law_kernels", "LAW_ARGS"]

LAW_ARGS = ("t", "q", "p", "prm", "indptr", "indices", "weights", "leader")
"""The arguments of a law kernel before its output ``out``."""


class CooperativeLaw(abc.ABC):
    """A cooperative law on ideal agents ``q_i' = p_i``, ``p_i' = u_i``.

    Every member is abstract; the laws of :mod:`l1coord.cooperative` and
    :class:`UserLaw` implement them.
    """

    @property
    @abc.abstractmethod
    def proximity_radius(self) -> float | None:
        """Range ``r`` of the disk graph the law runs on, or ``None`` for a fixed graph or
        schedule."""

    @property
    @abc.abstractmethod
    def uses_leader(self) -> bool:
        """Whether the law reads the virtual leader."""

    @abc.abstractmethod
    def pack(self) -> np.ndarray:
        """The law's parameters as one float64 array, the kernel's ``prm``."""

    @abc.abstractmethod
    def validate(self, q0, p0, topology) -> None:
        """Check the initial states and the graph assumptions of the law; raise on a violation."""

    @abc.abstractmethod
    def loop_kernels(self) -> dict[str, Kernel]:
        """The kernels a compiled loop binds, by alias; ``"law_accel"`` is the law's kernel."""

    @abc.abstractmethod
    def threaded_loop_kernels(self) -> dict[str, Kernel] | None:
        """The kernels of the threaded ideal-network integrator
        (``simulate_ideal(..., parallel=True)``), as :meth:`loop_kernels`, or ``None`` for a
        law without one.  Its ``law_accel`` must give the result of :meth:`loop_kernels`'s
        bit for bit, whatever the number of threads, when compiled inside a function
        compiled with ``parallel=True``."""


def library_law_kernels(law: CooperativeLaw, func: Callable) -> dict[str, Kernel]:
    """``{"law_accel": Kernel(func)}`` for a law whose kernel is a function of l1coord."""
    return {"law_accel": Kernel(func=func, role=f"cooperative law {type(law).__name__}")}


# the kernel bound as law_accel for a law of your own: its status is always -1
_USER_ADAPTER = """
def law_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    law_user(t, q, p, prm, indptr, indices, weights, leader, out)
    return -1
"""


def _law_arity(func: Callable) -> int:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            describe("accel", "a Python function defined with 'def'", func)
        ) from None
    params = list(sig.parameters.values())
    if any(p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.KEYWORD_ONLY) for p in params):
        raise ParameterTypeError(
            describe("accel", "a function of positional arguments only", str(sig))
        )
    n = len(params)
    if n not in (len(LAW_ARGS), len(LAW_ARGS) + 1):
        raise ParameterTypeError(
            describe(
                "accel",
                f"a function accel({', '.join(LAW_ARGS)}) returning u, or "
                f"accel({', '.join(LAW_ARGS)}, out) writing u into out",
                f"a function of {n} arguments {str(sig)}",
            )
        )
    return n


@dataclass(frozen=True, eq=False)
class UserLaw(CooperativeLaw):
    """A cooperative law of your own, from a plain Python function.

    Parameters
    ----------
    accel : callable
        ``accel(t, q, p, prm, indptr, indices, weights, leader)`` returning the
        controls ``u`` as an ``(N, dim)`` array, or the same arguments and ``out``,
        writing ``u`` into ``out``.  It may use ``math``, NumPy and loops over
        the CSR graph (row ``i``: the agents ``indices[indptr[i]:indptr[i + 1]]``
        that agent ``i`` listens to, weights ``weights[...]``); it is compiled
        with Numba inside the loop, like a user plant.  Collisions are not
        reported (the status is always ``-1``); the framework still stops a run
        whose real states leave ``divergence_bound``.
    params : array_like
        The law's parameters, passed as ``prm`` (may be empty).
    proximity_radius : float, optional
        Run on the disk graph of this range, recomputed from the positions at
        every evaluation (the topology must then be a ``ProximityTopology`` of
        this radius); ``None`` (default): on the topology's fixed graph or
        schedule.
    uses_leader : bool
        Whether ``accel`` reads ``leader``.
    name : str
        How the law is named in messages (default: the function's name).

    Examples
    --------
    Cucker-Smale alignment, ``u_i = (K / N) sum_j (p_j - p_i) / (1 + ||q_j - q_i||^2)^beta``
    (Cucker and Smale, IEEE TAC 52(5), 2007), on a complete graph::

        def cucker_smale(t, q, p, prm, indptr, indices, weights, leader):
            u = np.zeros_like(p)
            for i in range(q.shape[0]):
                for e in range(indptr[i], indptr[i + 1]):
                    j = indices[e]
                    r2 = np.sum((q[j] - q[i]) ** 2)
                    u[i] += prm[0] / q.shape[0] * (p[j] - p[i]) / (1.0 + r2) ** prm[1]
            return u

        law = UserLaw(cucker_smale, params=[1.0, 0.25])
    """

    accel: Callable
    params: np.ndarray = ()
    proximity_radius: float | None = None
    uses_leader: bool = False
    name: str = ""

    def __post_init__(self):
        func = getattr(self.accel, "py_func", self.accel)
        if not callable(func):
            raise ParameterTypeError(describe("accel", "a function", self.accel))
        arity = _law_arity(func)
        params = as_array("params", self.params)
        if params.ndim > 1:
            raise ShapeError(describe("params", "a flat array of numbers", f"shape {params.shape}"))
        params = np.ascontiguousarray(np.atleast_1d(params), dtype=np.float64)
        if self.proximity_radius is not None:
            object.__setattr__(
                self, "proximity_radius", positive("proximity_radius", self.proximity_radius)
            )
        if not isinstance(self.uses_leader, bool):
            raise ParameterTypeError(describe("uses_leader", "a bool", self.uses_leader))
        if not isinstance(self.name, str):
            raise ParameterTypeError(describe("name", "a string", self.name))
        object.__setattr__(self, "accel", func)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "_arity", arity)
        if not self.name:
            object.__setattr__(self, "name", getattr(func, "__name__", "user law"))

    def pack(self) -> np.ndarray:
        """``params``."""
        return self.params.copy()

    def validate(self, q0, p0, topology) -> None:
        """Check the states ``(N, dim)`` and that the topology is the kind the law runs on."""
        from .flocking import check_states, fixed_graphs

        q0, _ = check_states(q0, p0)
        if self.proximity_radius is None:
            fixed_graphs(topology, q0.shape[0])
            return
        if not isinstance(topology, ProximityTopology):
            raise ParameterTypeError(
                describe(
                    "topology",
                    f"a ProximityTopology of radius {self.proximity_radius!r} "
                    "(the law's proximity_radius)",
                    type(topology).__name__,
                )
            )
        if not math.isclose(topology.radius, self.proximity_radius, rel_tol=1e-12):
            raise ValidationError(
                describe(
                    "topology.radius",
                    f"the law's proximity_radius = {self.proximity_radius!r}",
                    topology.radius,
                )
            )

    def loop_kernels(self) -> dict[str, Kernel]:
        """``law_accel`` (status ``-1``) calling the user's function as ``law_user``."""
        returns = len(LAW_ARGS) if self._arity == len(LAW_ARGS) else None
        return {
            "law_user": Kernel(
                func=self.accel, returns=returns, role=f"cooperative law {self.name!r}"
            ),
            "law_accel": Kernel(
                source=_USER_ADAPTER, role=f"cooperative law {self.name!r}", uses=("law_user",)
            ),
        }

    def threaded_loop_kernels(self) -> None:
        """``None``: a law of your own runs on one thread."""
        return None

    def python_accel(self) -> Callable:
        """The law as a plain-Python kernel of the library signature (status ``-1``)."""
        func, returns = self.accel, self._arity == len(LAW_ARGS)

        def accel(t, q, p, prm, indptr, indices, weights, leader, out):
            if returns:
                out[:] = func(t, q, p, prm, indptr, indices, weights, leader)
            else:
                func(t, q, p, prm, indptr, indices, weights, leader, out)
            return -1

        return accel

    def trial(self, q, p, csr, leader) -> None:
        """One plain-Python call of ``accel`` at ``t = 0`` checking that it gives ``(N, dim)``
        controls (:func:`l1coord.sim.codegen.trial_call`).

        ``csr`` is the graph in force at ``t = 0``, or ``None`` for the disk graph of
        ``proximity_radius`` (computed here from ``q``)."""
        from ..sim.codegen import trial_call
        from .neighbors import proximity_neighbors

        kern = self.loop_kernels()["law_user"]
        if csr is None:
            csr = proximity_neighbors(q, self.proximity_radius)
        indptr, indices, weights = csr
        out = np.zeros(q.shape)
        trial_call(
            kern,
            (0.0, q.copy(), p.copy(), self.pack(), indptr, indices, weights, leader.copy()),
            out,
            out_name=f"u (shape {q.shape})",
            must_fill=True,
        )
        if not np.all(np.isfinite(out)):
            bad = np.argwhere(~np.isfinite(out))[0]
            raise ValidationError(
                describe(
                    "accel",
                    "finite controls at t = 0",
                    f"u[{bad[0]}, {bad[1]}] = {out[tuple(bad)]!r}",
                )
            )
