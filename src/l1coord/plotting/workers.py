"""Rendering figures in a separate process, beside the work of the calling one.

Matplotlib spends most of a figure's time in Python (layout, ticks, text), so
threads do not render two figures at once; a second process does.  Inside
:func:`render_workers`, :func:`submit` hands a figure function to a worker
process started when the block is entered, so its imports (NumPy, Matplotlib,
Pillow, the plotting modules) run while the caller simulates, and the caller
goes on with the other figures.  Outside the block, :func:`submit` calls the
function at once, in the calling process.

A plotter submits what it can render elsewhere first, renders the rest itself
and then waits for every handle (:func:`wait_all`), so it returns only when all
of its files are written.  Figure functions write atomically
(:func:`l1coord.sim.result.atomic_write`), so a file that exists is complete
whichever process wrote it.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

__all__ = ["render_workers", "submit", "wait_all", "Rendering"]

_ACTIVE: list[ProcessPoolExecutor] = []


def _start_worker() -> None:
    """Worker initialiser: leave Ctrl-C to the parent, which shuts the worker down, and
    exit without tearing the interpreter down once the pool lets the worker go (every
    file it wrote is closed by then, and the parent waits for that exit)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    atexit.register(os._exit, 0)


def _warm() -> int:
    """Import what the figure functions use (run in the worker when it starts)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import PIL.Image  # noqa: F401

    from . import framework, network  # noqa: F401

    return os.getpid()


@contextlib.contextmanager
def render_workers(processes: int = 1) -> Iterator[None]:
    """Render submitted figures in ``processes`` worker processes within the block.

    The workers are started (with the ``spawn`` method: a fresh interpreter,
    safe whatever threads the caller runs) and import the plotting modules at
    once, while the block's own work goes on.  On leaving the block, the
    workers finish the figures they were given and exit.  As with every use of
    ``spawn``, a script that enters the block must guard its own top level
    with ``if __name__ == "__main__":``.

    Parameters
    ----------
    processes : int
        Number of worker processes, ``>= 1``.
    """
    import multiprocessing

    from .._validate import positive_int

    processes = positive_int("processes", processes)
    pool = ProcessPoolExecutor(
        processes, mp_context=multiprocessing.get_context("spawn"), initializer=_start_worker
    )
    try:
        for _ in range(processes):
            pool.submit(_warm)
        _ACTIVE.append(pool)
        yield
    finally:
        if pool in _ACTIVE:
            _ACTIVE.remove(pool)
        pool.shutdown(wait=True, cancel_futures=True)


class Rendering:
    """Handle of a submitted figure function (see :func:`submit`)."""

    def __init__(self, fn: Callable, args: tuple, kwargs: dict, future: Future | None):
        self._call = (fn, args, kwargs)
        self._future = future
        self._done = False
        self._value: Any = None

    def result(self) -> Any:
        """Wait for the function and return its value (or raise its exception).

        If the worker process died, the function is called here instead.
        """
        if not self._done:
            fn, args, kwargs = self._call
            if self._future is None:
                self._value = fn(*args, **kwargs)
            else:
                try:
                    self._value = self._future.result()
                except BrokenProcessPool:
                    self._value = fn(*args, **kwargs)
            self._done = True
        return self._value

    def __getstate__(self) -> dict:
        # a handle travels without its future: the value if it is there, else the call
        state = dict(self.__dict__)
        future = state.pop("_future")
        if not self._done and future is not None and future.done() and not future.exception():
            state["_done"], state["_value"] = True, future.result()
        state["_future"] = None
        return state

    def wait(self) -> None:
        """Wait for the function to finish (in a worker), without its value or exception."""
        if self._future is not None:
            self._future.exception()


def submit(fn: Callable, *args: Any, kwargs: Mapping[str, Any] | None = None) -> Rendering:
    """Render ``fn(*args, **kwargs)`` in a worker within :func:`render_workers`.

    ``fn`` must be a module-level function and its arguments (``args``, and the
    keyword arguments in the mapping ``kwargs``) picklable.  Outside
    :func:`render_workers`, ``fn`` runs when the result is asked for
    (``Rendering.result()``), in the calling process.
    """
    kwargs = dict(kwargs or {})
    future = None
    if _ACTIVE:
        try:
            future = _ACTIVE[-1].submit(fn, *args, **kwargs)
        except BrokenProcessPool:
            future = None
    return Rendering(fn, args, kwargs, future)


def wait_all(handles: Iterable[Rendering]) -> list:
    """The results of ``handles``, in order, once every one has finished.

    Every handle is waited for even when one fails (so no worker still writes
    into a directory the caller is about to remove); the first failure is then
    raised.
    """
    handles = list(handles)
    try:
        return [h.result() for h in handles]
    finally:
        for h in handles:
            h.wait()
