"""What every compiled loop of l1coord shares around its template.

The single-plant loop (:func:`l1coord.sim.simulate`), the ideal network
(:func:`l1coord.cooperative.simulate_ideal`) and the chapter-5 framework
(:func:`l1coord.framework.simulate_framework`) each keep their own loop
template; this module holds the parts they have in common:

* :func:`sample_steps`: the timing check of a sampled controller (``T_s`` a
  whole multiple of ``h``);
* :func:`chunks`: cutting a horizon into compiled calls of about 0.2 s, so
  signals and progress are served between them;
* :func:`topology_segments`: the pieces of a horizon with one graph each, and
  :func:`topology_from_step`: the schedule a loop starting at a later step sees;
* :func:`warm_up`: the first compiled call, with the culprit named when it
  fails (:func:`l1coord.sim.codegen.diagnose`) and the compile time measured;
* :class:`~l1coord.sim.result.Status`: the outcome of a run.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Iterator, Mapping

from .._budget import check_steps
from .._validate import steps_per
from ..errors import CompilationError, ParameterTypeError, ValidationError, describe
from .codegen import Kernel, diagnose, numba_reason, runtime_error
from .result import Status

__all__ = [
    "CHUNK_SECONDS",
    "Status",
    "chunks",
    "sample_steps",
    "topology_from_step",
    "topology_segments",
    "warm_up",
]

#: Target wall time [s] of one compiled call of a chunked loop.
CHUNK_SECONDS = 0.2


def chunks(n: int, *, first: int = 2000, target: float = CHUNK_SECONDS) -> Iterator:
    """Yield ``(k0, k1)`` cutting ``range(n)`` into pieces of about ``target`` seconds each.

    The consumer runs one piece between two ``next`` calls; the piece size
    adapts to the measured time, so a compiled loop returns to Python (where
    signals such as Ctrl-C are handled) several times a second.
    """
    k, size = 0, max(1, int(first))
    while k < n:
        stop = min(n, k + size)
        t = _time.perf_counter()
        yield k, stop
        dt = _time.perf_counter() - t
        size = max(1, min(4 * size, int(size * target / max(dt, 1e-9))))
        k = stop


def sample_steps(T_s: float | None, h: float) -> int:
    """Steps of ``h`` per sampling period ``T_s`` (1 for a controller without one).

    Raises a :class:`~l1coord.errors.ValidationError` naming ``T_s`` unless it is
    a whole multiple of ``h``.
    """
    if T_s is None:
        return 1
    check_steps("T_s", float(T_s), h)
    return steps_per("T_s", float(T_s), h)


def topology_segments(law, topology, n_steps: int, h: float) -> list[tuple[int, int, tuple | None]]:
    """``(start, stop, csr or None)`` pieces of the horizon with one graph each.

    ``csr`` is ``(indptr, indices, weights)`` of the graph in force; ``None``
    for a law on the disk graph of its ``proximity_radius`` (recomputed in the
    loop).  The switching times of a :class:`~l1coord.graphs.SwitchingTopology`
    must be multiples of ``h``.
    """
    from ..graphs import FixedTopology, ProximityTopology, SwitchingTopology

    if law.proximity_radius is not None:
        if not isinstance(topology, ProximityTopology):
            raise ParameterTypeError(
                describe("topology", "a ProximityTopology for this law", type(topology).__name__)
            )
        return [(0, n_steps, None)]
    if isinstance(topology, FixedTopology):
        return [(0, n_steps, topology.csr())]
    if isinstance(topology, SwitchingTopology):
        starts = [0]
        for tk in topology.times[1:]:
            starts.append(steps_per("topology.times", float(tk), h) if tk > 0 else 0)
        out = []
        for idx, s in enumerate(starts):
            e = starts[idx + 1] if idx + 1 < len(starts) else n_steps
            s, e = min(s, n_steps), min(e, n_steps)
            if e > s:
                out.append((s, e, topology.graphs[idx].csr()))
        return out
    if isinstance(topology, ProximityTopology):
        raise ParameterTypeError(
            describe("topology", "a FixedTopology or SwitchingTopology", "ProximityTopology")
        )
    raise ParameterTypeError(
        describe(
            "topology",
            "a FixedTopology, ProximityTopology or SwitchingTopology",
            type(topology).__name__,
        )
    )


def topology_from_step(topology, k0: int, h: float):
    """The topology of a loop whose step 0 is step ``k0`` (time ``k0 h``) of a run of
    ``topology`` with step ``h``: for a :class:`~l1coord.graphs.SwitchingTopology`, the
    graph in force at step ``k0`` from time 0 and each later switch ``k0 h`` earlier,
    switching at the same steps as :func:`topology_segments` does for the whole run;
    any other topology as it is.  (A resumed run: :mod:`l1coord.distributed`.)
    """
    from ..graphs import SwitchingTopology

    k0 = int(k0)
    if k0 < 0:
        raise ValidationError(describe("k0", "a step >= 0", k0))
    if not isinstance(topology, SwitchingTopology) or k0 == 0:
        return topology
    starts = [0] + [steps_per("topology.times", float(tk), h) for tk in topology.times[1:]]
    first = max(i for i, s in enumerate(starts) if s <= k0)
    return SwitchingTopology(
        times=[0.0] + [(s - k0) * h for s in starts[first + 1 :]],
        graphs=topology.graphs[first:],
    )


def warm_up(
    call: Callable[[], object],
    kernels: Mapping[str, Kernel],
    signatures: Mapping[str, tuple] | None = None,
    *,
    what: str = "the loop",
) -> float:
    """Make the first compiled call ``call()`` (it compiles, or loads from the cache);
    return its wall time.

    A Numba error becomes a :class:`~l1coord.errors.CompilationError` naming the
    user kernel that Numba rejects (each compiled alone with ``signatures``,
    alias -> argument types, :func:`~l1coord.sim.codegen.diagnose`); an error a
    kernel raises becomes a :class:`~l1coord.errors.KernelError` naming it.
    """
    t0 = _time.perf_counter()
    try:
        call()
    except CompilationError:
        raise
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):
            culprit = diagnose(kernels, signatures or {})
            raise CompilationError(
                culprit or f"{what} could not be built: {numba_reason(exc)}"
            ) from None
        raise runtime_error(kernels, exc, "at t = 0") from exc
    return _time.perf_counter() - t0
