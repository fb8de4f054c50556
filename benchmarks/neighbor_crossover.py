"""Group size from which the cell list beats the dense neighbour loop.

What is measured
----------------
The per-call time of the two compiled neighbour searches of
:mod:`l1coord.cooperative.neighbors`, :func:`~l1coord.cooperative.neighbors.proximity_dense`
(the O(N^2) double loop) and :func:`~l1coord.cooperative.neighbors.proximity_cell_list`
(the dense-grid cell list), on the same positions: agents on a 2-D square lattice of
spacing 5.5 with uniform jitter of +-0.1 spacing, radius 8.4 (7-9 neighbours per agent,
the flocking density).  Each time is the best of ``repeats`` calls after a warm-up call.
This is the measurement behind
:data:`~l1coord.cooperative.neighbors.CELL_LIST_CROSSOVER`, the group size from which
:func:`~l1coord.cooperative.neighbors.proximity_auto` uses the cell list.

Both paths return identical CSR arrays (rows sorted), so the choice changes only the
time; :func:`agreement` checks that on the lattices measured (the test suite runs it too,
and the script exits with status 1 when it fails).

Run: ``python benchmarks/neighbor_crossover.py`` (a few seconds once the kernels are in
Numba's on-disk cache).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from l1coord.cooperative.neighbors import CELL_LIST_CROSSOVER, _compiled, cell_list_work_size

SIZES = (16, 24, 32, 40, 48, 64, 96, 128, 256)


def lattice(n: int, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` agents on a 2-D square lattice of ``spacing``, jittered by +-0.1 spacing."""
    side = int(math.ceil(math.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    return np.ascontiguousarray(spacing * (g + rng.uniform(-0.1, 0.1, g.shape)))


def measure_crossover(
    sizes: Sequence[int] = (16, 32, 48, 64, 96, 128, 192, 256),
    repeats: int = 200,
    spacing: float = 5.5,
    radius: float = 8.4,
    seed: int = 0,
) -> dict[int, tuple[float, float]]:
    """Time both compiled paths; the measurement behind ``CELL_LIST_CROSSOVER``.

    Agents sit on a 2-D square lattice of the given spacing with uniform jitter
    of +-0.1 spacing.  Returns ``{n: (dense_seconds, cell_seconds)}``, each the
    best of ``repeats`` calls.
    """
    rng = np.random.default_rng(seed)
    dense, cell = _compiled("proximity_dense"), _compiled("proximity_cell_list")
    out = {}
    for n in sizes:
        q = lattice(n, spacing, rng)
        indptr = np.zeros(n + 1, np.int64)
        indices = np.zeros(16 * n, np.int64)
        weights = np.zeros(16 * n)
        work = np.zeros(cell_list_work_size(n, 2), np.int64)
        best_d = best_c = math.inf
        dense(q, radius, indptr, indices, weights)
        cell(q, radius, work, indptr, indices, weights)
        for _ in range(repeats):
            t0 = time.perf_counter()
            dense(q, radius, indptr, indices, weights)
            t1 = time.perf_counter()
            cell(q, radius, work, indptr, indices, weights)
            t2 = time.perf_counter()
            best_d, best_c = min(best_d, t1 - t0), min(best_c, t2 - t1)
        out[n] = (best_d, best_c)
    return out


def agreement(
    sizes: Sequence[int] = SIZES, spacing: float = 5.5, radius: float = 8.4, seed: int = 0
) -> dict[int, tuple[int, bool]]:
    """``{n: (pairs, identical)}``: both timed paths return the same CSR arrays.

    ``pairs`` is the number of neighbour entries the dense loop found (so an empty graph,
    which both would trivially agree on, is visible); ``identical`` that the cell list
    returned the same ``indptr``, ``indices`` and ``weights``.
    """
    rng = np.random.default_rng(seed)
    dense, cell = _compiled("proximity_dense"), _compiled("proximity_cell_list")
    out = {}
    for n in sizes:
        q = lattice(n, spacing, rng)
        arrays = []
        for fn, extra in ((dense, ()), (cell, (np.zeros(cell_list_work_size(n, 2), np.int64),))):
            indptr = np.zeros(n + 1, np.int64)
            indices = np.zeros(16 * n, np.int64)
            weights = np.zeros(16 * n)
            nnz = fn(q, radius, *extra, indptr, indices, weights)
            arrays.append((int(nnz), indptr, indices[:nnz], weights[:nnz]))
        (nd, *a), (nc, *b) = arrays
        same = nd == nc and all(np.array_equal(x, y) for x, y in zip(a, b))
        out[n] = (nd, bool(same))
    return out


def main() -> int:
    times = measure_crossover(SIZES, repeats=300)
    print("N        dense [us]  cell list [us]")
    for n, (d, c) in times.items():
        print(f"{n:<8} {d * 1e6:10.1f} {c * 1e6:15.1f}")
    faster = [n for n, (d, c) in times.items() if c < d]
    first = min(faster) if faster else None
    print(
        f"\nsmallest measured N where the cell list is faster: {first} "
        f"(CELL_LIST_CROSSOVER = {CELL_LIST_CROSSOVER})"
    )
    check = agreement()
    ok = all(same and pairs > 0 for pairs, same in check.values())
    print("agreement (identical CSR arrays on every lattice):", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
