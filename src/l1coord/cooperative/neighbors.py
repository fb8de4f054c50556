"""Neighbour search for the proximity (disk) graph, in compiled code.

Agent ``i`` listens to every agent ``j != i`` with ``||q_j - q_i|| < radius``
(strict, Euclidean; Olfati-Saber 2006, eq. (3)).  The result is written as CSR
arrays ``(indptr, indices, weights)``: row ``i`` lists, **in ascending order**,
the neighbours of ``i``, with weight 1.  Sorting the rows makes both search paths
below return identical arrays, so the forces computed from them agree to the
last bit.

Paths, one signature family (kernels in the sense of ``docs/kernels.md``):

* :func:`proximity_cell_list` — O(N) for bounded density; it is
  :func:`proximity_grid`: a dense grid of cells of side ``radius`` (a quarter of
  it along the first axis) over the agents' bounding box, agents ordered by
  linear cell index with a counting sort, and the candidates of each agent read
  as ``3^(dim-1)`` contiguous ranges of that order (three in 2-D).  When the
  bounding box holds more cells than the scratch space allows (agents spread
  far apart), it falls back to
* :func:`proximity_hashed` — a hashed cell list (spatial hash of the cell into
  a table of ``2^k >= 2N`` buckets, counting sort by bucket, then the
  ``3^dim`` neighbouring cells of each agent).  Candidates are accepted only
  when their cell equals the visited cell, so hash collisions cost time, never
  correctness or duplicates.
* :func:`proximity_dense` — O(N^2) double loop, faster for small groups.

The cell lists share the int64 scratch array ``work`` of length
:func:`cell_list_work_size`.  :func:`proximity_auto` picks the dense loop or
the cell list with :data:`CELL_LIST_CROSSOVER`.

All return the number of neighbour pairs ``nnz``.  When ``nnz`` exceeds
``len(indices)`` they stop writing entries (``indptr`` is still complete) and the
caller must grow ``indices`` and ``weights`` to at least ``nnz`` and call again.
Slots of ``indices`` and ``weights`` past ``nnz`` (within the capacity) may
receive scratch values.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import prange
from numba.extending import overload, register_jitable

from .._validate import as_array, positive
from ..errors import ValidationError, describe

__all__ = [
    "CELL_LIST_CROSSOVER",
    "cell_list_table_size",
    "cell_list_work_size",
    "proximity_cell_list",
    "proximity_grid",
    "proximity_hashed",
    "proximity_dense",
    "proximity_auto",
    "proximity_search",
    "proximity_auto_parallel",
    "parallel_parts",
    "proximity_neighbors",
]

CELL_LIST_CROSSOVER = 36
"""Group size from which :func:`proximity_auto` uses the cell list instead of the dense loop.

Measured on the development machine (2 shared cores, numba 0.68) with
``benchmarks/neighbor_crossover.py`` after the dense-grid cell list replaced the hashed
one: 2-D jittered square lattice of spacing 5.5 at radius 8.4 (7-9 neighbours
per agent, the flocking density), best of 300 calls.  Per-call times, dense /
cell list in microseconds: N=16: 0.8/1.3, N=24: 1.4/1.9, N=32: 2.3/2.5,
N=40: 3.3/3.0, N=48: 4.6/3.9, N=64: 7.5/5.0, N=96: 15.7/7.7, N=128: 27.0/9.9,
N=256: 106/20 (a second run agreed within 20 %).  The curves cross between 32
and 40 agents; 35 and fewer use the dense loop.  (With the hashed list the
crossover was at 64.)  Both paths give identical arrays, so the choice changes
only the time.
"""


_X_SPLIT = 4
"""The grid's cells are ``radius / _X_SPLIT`` wide along the first axis (fewer when the grid
would have too many cells): an agent's candidates then span ``2 + 1 / _X_SPLIT`` radii along it
instead of 3.  Measured with ``benchmarks/flocking_scale.py``'s lattice (2-D, about 7
neighbours, best of 7): the search took 0.84 of its time with cells of ``radius`` at 10,000
agents (466 us against 554 us), 0.85 at 100,000 and 0.84 at 1,000; a split of 2 gave 0.92, 3
gave 0.90."""

_CELL_MARGIN = 1.0 + 1e-9
"""Cells are ``radius * _CELL_MARGIN`` wide: a pair closer than ``radius`` is then
never two cells apart because of rounding in ``(q - lo) / side``."""


@register_jitable
def cell_list_table_size(n):
    """Hash-table size: the smallest power of two ``>= max(2 n, 16)``."""
    m = 16
    while m < 2 * n:
        m *= 2
    return m


@register_jitable
def cell_list_work_size(n, dim):
    """Length of the int64 scratch array ``work`` of :func:`proximity_cell_list`."""
    m = cell_list_table_size(n)
    return n * (2 + dim) + 2 * m + 1


@register_jitable
def _cell_hash(c0, c1, c2, mask):
    return ((c0 * 73856093) ^ (c1 * 19349663) ^ (c2 * 83492791)) & mask


@register_jitable
def _cell_of(x):
    # the hashed list's cell index floor(x), or 0 for a coordinate that is not a number or
    # beyond 2^62 cells (such an agent meets no neighbour: no distance to it is below radius)
    if abs(x) < 4.6e18:
        return int(math.floor(x))
    return 0


@register_jitable
def _sort_row(indices, lo, hi):
    # insertion sort of indices[lo:hi] (rows are short)
    for a in range(lo + 1, hi):
        v = indices[a]
        b = a - 1
        while b >= lo and indices[b] > v:
            indices[b + 1] = indices[b]
            b -= 1
        indices[b + 1] = v


@register_jitable
def proximity_dense(q, radius, indptr, indices, weights):
    """Disk-graph CSR by the O(N^2) double loop.

    Parameters
    ----------
    q : (n, dim) float64
        Positions.
    radius : float
        Interaction range (strict ``<``).
    indptr : (n + 1,) int64, out
    indices : (capacity,) int64, out
    weights : (capacity,) float64, out
        Filled with 1.

    Returns
    -------
    int
        ``nnz``; entries beyond ``capacity`` are not written.
    """
    n, dim = q.shape
    cap = indices.shape[0]
    r2max = radius * radius
    nnz = 0
    for i in range(n):
        indptr[i] = nnz
        for j in range(n):
            if j == i:
                continue
            r2 = 0.0
            for k in range(dim):
                dq = q[j, k] - q[i, k]
                r2 += dq * dq
            if r2 < r2max:
                if nnz < cap:
                    indices[nnz] = j
                    weights[nnz] = 1.0
                nnz += 1
    indptr[n] = nnz
    return nnz


@register_jitable
def proximity_hashed(q, radius, work, indptr, indices, weights):
    """Disk-graph CSR by a hashed cell list, O(N) for bounded density, any spread of the agents.

    Parameters
    ----------
    q : (n, dim) float64
        Positions, ``dim`` 1 to 3.
    radius : float
        Interaction range (strict ``<``) and cell side.
    work : (>= cell_list_work_size(n, dim),) int64
        Scratch space.
    indptr, indices, weights
        As in :func:`proximity_dense`.

    Returns
    -------
    int
        ``nnz``; entries beyond ``capacity`` are not written.
    """
    n, dim = q.shape
    cap = indices.shape[0]
    m = cell_list_table_size(n)
    mask = m - 1
    # work layout: keys[n] | order[n] | cells[n*dim] | start[m+1] | cursor[m]
    o_order = n
    o_cells = 2 * n
    o_start = o_cells + n * dim
    o_cursor = o_start + m + 1
    inv = 1.0 / (radius * _CELL_MARGIN)
    lo0, _, lo1, _, lo2, _ = _grid_bounds(q, _grid_box(q, 0, n))
    for s in range(m + 1):
        work[o_start + s] = 0
    for i in range(n):
        c0 = _cell_of((q[i, 0] - lo0) * inv)
        c1 = _cell_of((q[i, 1] - lo1) * inv) if dim > 1 else 0
        c2 = _cell_of((q[i, 2] - lo2) * inv) if dim > 2 else 0
        work[o_cells + i * dim] = c0
        if dim > 1:
            work[o_cells + i * dim + 1] = c1
        if dim > 2:
            work[o_cells + i * dim + 2] = c2
        key = _cell_hash(c0, c1, c2, mask)
        work[i] = key
        work[o_start + key + 1] += 1
    for s in range(m):
        work[o_start + s + 1] += work[o_start + s]
        work[o_cursor + s] = work[o_start + s]
    for i in range(n):  # stable counting sort by bucket
        key = work[i]
        work[o_order + work[o_cursor + key]] = i
        work[o_cursor + key] += 1

    r2max = radius * radius
    n1 = 3 if dim > 1 else 1
    n2 = 3 if dim > 2 else 1
    nnz = 0
    for i in range(n):
        indptr[i] = nnz
        row0 = nnz
        b0 = work[o_cells + i * dim]
        b1 = work[o_cells + i * dim + 1] if dim > 1 else 0
        b2 = work[o_cells + i * dim + 2] if dim > 2 else 0
        for d0 in range(3):
            c0 = b0 + d0 - 1
            if c0 < 0:
                continue
            for d1 in range(n1):
                c1 = b1 + d1 - 1 if dim > 1 else 0
                if c1 < 0:
                    continue
                for d2 in range(n2):
                    c2 = b2 + d2 - 1 if dim > 2 else 0
                    if c2 < 0:
                        continue
                    key = _cell_hash(c0, c1, c2, mask)
                    for s in range(work[o_start + key], work[o_start + key + 1]):
                        j = work[o_order + s]
                        if j == i:
                            continue
                        r2 = 0.0
                        for k in range(dim):
                            dq = q[j, k] - q[i, k]
                            r2 += dq * dq
                        if not r2 < r2max:  # also a NaN distance
                            continue
                        # accept j only from its own cell (hash collisions visit it twice)
                        if work[o_cells + j * dim] != c0:
                            continue
                        if dim > 1 and work[o_cells + j * dim + 1] != c1:
                            continue
                        if dim > 2 and work[o_cells + j * dim + 2] != c2:
                            continue
                        if nnz < cap:
                            indices[nnz] = j
                            weights[nnz] = 1.0
                        nnz += 1
        if nnz <= cap:
            _sort_row(indices, row0, nnz)
    indptr[n] = nnz
    return nnz


@register_jitable
def proximity_grid(q, radius, work, indptr, indices, weights):
    """Disk-graph CSR by a dense-grid cell list; :func:`proximity_hashed` when the grid is too
    large.

    Cells of side ``radius`` (times ``1 + 1e-9``, so a pair closer than
    ``radius`` is never more than one cell apart after rounding), split into
    ``s`` along the first axis, cover the bounding box of the agents:
    ``n_0 x n_1 (x n_2)`` cells, linear index ``c_0 + n_0 (c_1 + n_1 c_2)``.  A
    stable counting sort orders the agents by linear cell index; the candidates of
    agent ``i`` are then ``3^(dim-1)`` *contiguous* ranges of that order (the
    ``2 s + 1`` cells ``c_0 - s .. c_0 + s`` of each neighbouring row), with no
    hashing and no check of a candidate's cell.  ``s`` is 4 (``_X_SPLIT``), or
    the largest that keeps the grid within ``2 m`` cells (``m`` =
    :func:`cell_list_table_size`, so at least ``4 N``).  When even ``s = 1`` gives
    more cells (agents spread far apart relative to ``radius``), it falls back to
    the hashed list, whose table does not depend on the spread.

    Parameters and return value as :func:`proximity_hashed` (same ``work``).
    """
    n, dim = q.shape
    nc0, nc1, nc2, split = _grid_setup(q, radius, work)
    if nc0 == 0:  # also for non-finite positions
        return proximity_hashed(q, radius, work, indptr, indices, weights)
    return _grid_scan(q, radius * radius, work, nc0, nc1, nc2, split, indptr, indices, weights)


@register_jitable
def _grid_setup(q, radius, work):
    # proximity_grid's grid: the bounding box, each agent's cell (work[2n:2n + n dim]), the
    # agents ordered by linear cell index (work[n:2n]) and each cell's first slot in that
    # order (work[2n + n dim:]).  Returns (n_0, n_1, n_2, split), or n_0 = 0 when the grid
    # would have more than 2 m cells (agents spread far apart, or non-finite positions)
    n, dim = q.shape
    box = _grid_bounds(q, _grid_box(q, 0, n))
    grid = _grid_shape(n, radius, box)
    nc0, nc1, nc2, split, invx = grid
    if nc0 > 0:
        _grid_cells(q, radius, box, grid, 0, n, work)
        _grid_sort(n, dim, nc0 * nc1 * nc2, work)
    return nc0, nc1, nc2, split


@register_jitable
def _grid_box(q, i0, i1):
    # the extremes (lo_0, hi_0, lo_1, hi_1, lo_2, hi_2) of the coordinates of agents
    # i0 .. i1 - 1 other than NaN (+-inf when there are none; 0 for the missing axes).  The
    # extremes of numbers do not depend on the order, so parts' boxes combine exactly
    dim = q.shape[1]
    lo0 = lo1 = lo2 = math.inf
    hi0 = hi1 = hi2 = -math.inf
    if dim < 2:
        lo1 = hi1 = 0.0
    if dim < 3:
        lo2 = hi2 = 0.0
    for i in range(i0, i1):
        lo0 = min(lo0, q[i, 0])  # a NaN second argument is passed over
        hi0 = max(hi0, q[i, 0])
        if dim > 1:
            lo1 = min(lo1, q[i, 1])
            hi1 = max(hi1, q[i, 1])
        if dim > 2:
            lo2 = min(lo2, q[i, 2])
            hi2 = max(hi2, q[i, 2])
    return lo0, hi0, lo1, hi1, lo2, hi2


@register_jitable
def _grid_bounds(q, box):
    # the bounding box of the grid from the agents' extremes: agent 0's coordinates folded
    # in first, so a NaN there gives a NaN box (refused by _grid_shape) and any other NaN
    # is passed over; zeros for no agents
    n, dim = q.shape
    lo0, hi0, lo1, hi1, lo2, hi2 = box
    if n == 0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    lo0 = min(q[0, 0], lo0)
    hi0 = max(q[0, 0], hi0)
    if dim > 1:
        lo1 = min(q[0, 1], lo1)
        hi1 = max(q[0, 1], hi1)
    if dim > 2:
        lo2 = min(q[0, 2], lo2)
        hi2 = max(q[0, 2], hi2)
    return lo0, hi0, lo1, hi1, lo2, hi2


@register_jitable
def _grid_shape(n, radius, box):
    # the grid over the bounding box: (n_0, n_1, n_2, split, cells per unit length along
    # the first axis), n_0 = 0 for more than 2 m cells
    lo0, hi0, lo1, hi1, lo2, hi2 = box
    if not (math.isfinite(hi0 - lo0) and math.isfinite(hi1 - lo1) and math.isfinite(hi2 - lo2)):
        return 0, 0, 0, 0, 0.0  # a NaN first agent or an infinite coordinate
    m = cell_list_table_size(n)
    inv = 1.0 / (radius * _CELL_MARGIN)
    e1 = math.floor((hi1 - lo1) * inv) + 1.0
    e2 = math.floor((hi2 - lo2) * inv) + 1.0
    # the first axis in cells of radius / split: the candidates of an agent span 2 split + 1
    # of them, 2 + 1 / split radii instead of 3, in as many contiguous ranges
    split = _X_SPLIT
    invx = inv * split
    e0 = math.floor((hi0 - lo0) * invx) + 1.0
    while split > 1 and not e0 * e1 * e2 <= 2.0 * m:
        split -= 1
        invx = inv * split
        e0 = math.floor((hi0 - lo0) * invx) + 1.0
    if not e0 * e1 * e2 <= 2.0 * m:
        return 0, 0, 0, 0, 0.0
    return int(e0), int(e1), int(e2), split, invx


@register_jitable
def _grid_cells(q, radius, box, grid, i0, i1, work):
    # the cells of agents i0 .. i1 - 1 into work[2n:2n + n dim], their linear indices (the
    # keys) into work[:n].  An agent with a NaN coordinate (the box passes over it) goes to
    # cell 0 of that axis, where it meets no neighbour: no distance to it is below radius
    n, dim = q.shape
    lo0, hi0, lo1, hi1, lo2, hi2 = box
    nc0, nc1, nc2, split, invx = grid
    inv = 1.0 / (radius * _CELL_MARGIN)
    o_cells = 2 * n
    for i in range(i0, i1):
        x0 = (q[i, 0] - lo0) * invx
        c0 = min(int(x0 if x0 >= 0.0 else 0.0), nc0 - 1)
        c1 = c2 = 0
        if dim > 1:
            x1 = (q[i, 1] - lo1) * inv
            c1 = min(int(x1 if x1 >= 0.0 else 0.0), nc1 - 1)
        if dim > 2:
            x2 = (q[i, 2] - lo2) * inv
            c2 = min(int(x2 if x2 >= 0.0 else 0.0), nc2 - 1)
        work[o_cells + i * dim] = c0
        if dim > 1:
            work[o_cells + i * dim + 1] = c1
        if dim > 2:
            work[o_cells + i * dim + 2] = c2
        work[i] = c0 + nc0 * (c1 + nc1 * c2)


@register_jitable
def _grid_sort(n, dim, n_cells, work):
    # the agents by key, a stable counting sort: work[n:2n] the order, work[2n + n dim + c]
    # the first slot of cell c (layout: keys[n] | order[n] | cells[n*dim] | start[n_cells + 1])
    o_order = n
    o_start = 2 * n + n * dim
    for s in range(n_cells + 1):
        work[o_start + s] = 0
    for i in range(n):
        work[o_start + work[i]] += 1
    for s in range(n_cells):  # inclusive prefix sums: end of each cell
        work[o_start + s + 1] += work[o_start + s]
    for i in range(n - 1, -1, -1):  # start[c] ends as the first slot of c
        key = work[i]
        work[o_start + key] -= 1
        work[o_order + work[o_start + key]] = i


@register_jitable
def _grid_scan(q, r2max, work, nc0, nc1, nc2, split, indptr, indices, weights):
    # the candidate scan of proximity_grid: 3^(dim-1) contiguous ranges per agent
    # (_scan_rows_2d, _scan_rows), each row unsorted into weights, then the rows in
    # ascending order by a transpose (_transpose_rows).  Returns nnz; past the capacity
    # indptr is still complete
    n, dim = q.shape
    cap = min(indices.shape[0], weights.shape[0])
    if dim == 2:
        _scan_rows_2d(q, r2max, work, nc0, nc1, split, 0, n, indptr, weights, 0, cap)
    else:
        _scan_rows(q, r2max, work, nc0, nc1, nc2, split, 0, n, indptr, weights, 0, cap)
    indptr[0] = 0
    for i in range(n):
        indptr[i + 1] += indptr[i]
    nnz = indptr[n]
    if nnz <= indices.shape[0]:
        _transpose_rows(n, indptr, indices, weights, work)
    return nnz


@register_jitable
def _transpose_rows(n, indptr, indices, weights, work):
    # The disk graph is symmetric (the squared distance is computed exactly alike from
    # both ends), so row j lists the agents i whose unsorted rows (in weights) hold j:
    # appending i to row j for i = 0, 1, ... writes every row of indices in ascending
    # order, with no sort.  Then weights is set to 1.  work[:n] (the cell keys, no longer
    # needed) holds a cursor per row
    for i in range(n):
        work[i] = indptr[i]
    for i in range(n):
        for s in range(indptr[i], indptr[i + 1]):
            j = int(weights[s])
            indices[work[j]] = i
            work[j] += 1
    for s in range(indptr[n]):
        weights[s] = 1.0


@register_jitable
def proximity_cell_list(q, radius, work, indptr, indices, weights):
    """Disk-graph CSR by a cell list, O(N) for bounded density: :func:`proximity_grid`.

    The dense grid, or the hashed list (:func:`proximity_hashed`) for agents
    spread far apart relative to ``radius``.  Both give the same arrays.

    Parameters
    ----------
    q : (n, dim) float64
        Positions, ``dim`` 1 to 3.
    radius : float
        Interaction range (strict ``<``) and cell side.
    work : (>= cell_list_work_size(n, dim),) int64
        Scratch space.
    indptr, indices, weights
        As in :func:`proximity_dense`.

    Returns
    -------
    int
        ``nnz``; entries beyond ``capacity`` are not written.
    """
    return proximity_grid(q, radius, work, indptr, indices, weights)


@register_jitable
def proximity_auto(q, radius, work, indptr, indices, weights):
    """:func:`proximity_dense` below :data:`CELL_LIST_CROSSOVER` agents, else
    :func:`proximity_cell_list`."""
    if q.shape[0] < CELL_LIST_CROSSOVER:
        return proximity_dense(q, radius, indptr, indices, weights)
    return proximity_cell_list(q, radius, work, indptr, indices, weights)


def _threaded(func):
    """Declare ``func`` (plain Python, with ``prange`` loops) a function that compiled code
    inlines where it is called.

    Numba compiles a called function on its own, with its own flags, so a ``prange`` in it
    would run on one thread even when called from a function compiled with
    ``parallel=True``.  Inlined, its loops become the caller's: shared among threads in a
    ``parallel=True`` caller, ordinary loops in any other.  Plain Python runs ``func``
    itself (``prange`` is ``range`` there).
    """

    @overload(func, inline="always", strict=False)
    def _inlined(*args):
        return func

    return func


@register_jitable
def parallel_parts(n):
    """Number of parts into which the threaded kernels cut ``n`` rows: at least 256 rows
    each, at most 64 parts, at least 2.  It depends on ``n`` only, and the kernels'
    results do not depend on it or on the number of threads."""
    return min(64, max(2, n // 256))


@register_jitable
def _scan_rows_2d(q, r2max, work, nc0, nc1, split, i0, i1, indptr, buf, k, lim):
    # the grid's 2-D candidate scan of rows i0 .. i1 - 1, three contiguous ranges per agent:
    # each row unsorted into buf[k:lim], the candidate written at the next free slot before
    # the test and kept by advancing k (no unpredictable branch; slots past the rows hold
    # scratch values); each row's length into indptr[i + 1].  Returns the next free slot,
    # past lim when the rows did not fit
    n = q.shape[0]
    o_order = n
    o_cells = 2 * n
    o_start = o_cells + 2 * n
    for i in range(i0, i1):
        start = k
        b0 = work[o_cells + 2 * i]
        b1 = work[o_cells + 2 * i + 1]
        x_lo = b0 - split if b0 > split else 0
        x_hi = b0 + split if b0 + split < nc0 else nc0 - 1
        y_lo = b1 - 1 if b1 > 0 else 0
        y_hi = b1 + 1 if b1 + 1 < nc1 else nc1 - 1
        qi0 = q[i, 0]
        qi1 = q[i, 1]
        for c1 in range(y_lo, y_hi + 1):
            row = o_start + nc0 * c1
            for s in range(work[row + x_lo], work[row + x_hi + 1]):
                j = work[o_order + s]
                d0 = q[j, 0] - qi0
                d1 = q[j, 1] - qi1
                r2 = d0 * d0 + d1 * d1
                if k < lim:
                    buf[k] = j
                k += (r2 < r2max) & (j != i)
        indptr[i + 1] = k - start
    return k


@register_jitable
def _scan_rows(q, r2max, work, nc0, nc1, nc2, split, i0, i1, indptr, buf, k, lim):
    # _scan_rows_2d in any dimension (the candidates of _grid_scan)
    n, dim = q.shape
    o_order = n
    o_cells = 2 * n
    o_start = o_cells + n * dim
    n1 = 3 if dim > 1 else 1
    n2 = 3 if dim > 2 else 1
    for i in range(i0, i1):
        start = k
        b0 = work[o_cells + i * dim]
        b1 = work[o_cells + i * dim + 1] if dim > 1 else 0
        b2 = work[o_cells + i * dim + 2] if dim > 2 else 0
        x_lo = b0 - split if b0 > split else 0
        x_hi = b0 + split if b0 + split < nc0 else nc0 - 1
        for d2 in range(n2):
            c2 = b2 + d2 - 1 if dim > 2 else 0
            if c2 < 0 or c2 >= nc2:
                continue
            for d1 in range(n1):
                c1 = b1 + d1 - 1 if dim > 1 else 0
                if c1 < 0 or c1 >= nc1:
                    continue
                row = nc0 * (c1 + nc1 * c2)
                for s in range(work[o_start + row + x_lo], work[o_start + row + x_hi + 1]):
                    j = work[o_order + s]
                    r2 = 0.0
                    for a in range(dim):
                        dq = q[j, a] - q[i, a]
                        r2 += dq * dq
                    if k < lim:
                        buf[k] = j
                    k += (r2 < r2max) & (j != i)
        indptr[i + 1] = k - start
    return k


@_threaded
def proximity_auto_parallel(q, radius, work, indptr, indices, weights):
    """:func:`proximity_auto` with its work shared among threads: the same arrays.

    Compiled inside a function compiled with ``parallel=True`` (it is inlined there),
    the bounding box, the cells and the candidate scan of the dense grid run in
    :func:`parallel_parts` parts of the agents on all threads, each part writing its
    unsorted rows into its own share of ``weights``; the rows are then written in
    ascending order by a transpose in two halves run side by side (the disk graph is
    symmetric, so row ``j`` lists the agents whose rows hold ``j``: the first half of the
    agents, ascending, fills each row from its start, the second, descending, from its
    end).  The counting sort of the cells stays serial.  Fewer agents than
    :data:`CELL_LIST_CROSSOVER`, agents spread too far for the dense grid, and a part
    whose rows do not fit its share (``len(weights) // parts`` slots) take the serial
    paths.  Elsewhere it runs serially, with the same result.  Parameters and return
    value as :func:`proximity_auto`.
    """
    # (one return at the end: Numba inlines this function into its caller)
    n, dim = q.shape
    if n < CELL_LIST_CROSSOVER:
        nnz = proximity_dense(q, radius, indptr, indices, weights)
    else:
        nnz = _grid_parallel(q, radius, work, indptr, indices, weights)
    return nnz


@_threaded
def _grid_parallel(q, radius, work, indptr, indices, weights):
    # proximity_grid with the scan and the transpose shared among threads (see
    # proximity_auto_parallel)
    n, dim = q.shape
    parts = parallel_parts(n)
    # the grid as _grid_setup makes it: the bounding boxes of the parts and the cells on
    # all threads (the boxes' extremes into weights, free until the scan, when it has room;
    # the extremes are exact in any order), the counting sort serial
    box = _grid_box(q, 0, 0)
    if weights.shape[0] >= 6 * parts:
        for b in prange(parts):
            part = _grid_box(q, b * n // parts, (b + 1) * n // parts)
            for k in range(6):
                weights[6 * b + k] = part[k]
        lo0, hi0, lo1, hi1, lo2, hi2 = box
        for b in range(parts):
            lo0 = min(lo0, weights[6 * b])
            hi0 = max(hi0, weights[6 * b + 1])
            lo1 = min(lo1, weights[6 * b + 2])
            hi1 = max(hi1, weights[6 * b + 3])
            lo2 = min(lo2, weights[6 * b + 4])
            hi2 = max(hi2, weights[6 * b + 5])
        box = (lo0, hi0, lo1, hi1, lo2, hi2)
    else:
        box = _grid_box(q, 0, n)
    box = _grid_bounds(q, box)
    grid = _grid_shape(n, radius, box)
    nc0, nc1, nc2, split, invx = grid
    if nc0 > 0:
        for b in prange(parts):
            _grid_cells(q, radius, box, grid, b * n // parts, (b + 1) * n // parts, work)
        _grid_sort(n, dim, nc0 * nc1 * nc2, work)
    r2max = radius * radius
    share = weights.shape[0] // parts
    over = 0
    if nc0 > 0:
        for b in prange(parts):
            i0 = b * n // parts
            i1 = (b + 1) * n // parts
            lim = (b + 1) * share
            if dim == 2:
                k = _scan_rows_2d(
                    q, r2max, work, nc0, nc1, split, i0, i1, indptr, weights, b * share, lim
                )
            else:
                k = _scan_rows(
                    q,
                    r2max,
                    work,
                    nc0,
                    nc1,
                    nc2,
                    split,
                    i0,
                    i1,
                    indptr,
                    weights,
                    b * share,
                    lim,
                )
            over += k > lim
    nnz = 0
    if nc0 == 0:  # agents spread too far for the dense grid
        nnz = proximity_hashed(q, radius, work, indptr, indices, weights)
    elif over > 0:  # some rows did not fit their part's share: the serial scan
        nnz = _grid_scan(q, r2max, work, nc0, nc1, nc2, split, indptr, indices, weights)
    else:
        indptr[0] = 0
        for i in range(n):
            indptr[i + 1] += indptr[i]
        nnz = indptr[n]
    if nc0 > 0 and over == 0 and nnz <= indices.shape[0]:
        # The transpose in two halves of the sources side by side: the first half, agents
        # ascending, fills each row from its start (cursor work[j]); the second, agents
        # descending, from its end (cursor work[n + j]); so every row comes out ascending.
        # (The cell keys and order are no longer needed.)
        for j in prange(n):
            work[j] = indptr[j]
            work[n + j] = indptr[j + 1] - 1
        mid = parts // 2
        for g in prange(2):
            if g == 0:
                for b in range(mid):
                    src = b * share - indptr[b * n // parts]
                    for i in range(b * n // parts, (b + 1) * n // parts):
                        for s in range(indptr[i], indptr[i + 1]):
                            j = int(weights[src + s])
                            indices[work[j]] = i
                            work[j] += 1
            else:
                for b in range(parts - 1, mid - 1, -1):
                    src = b * share - indptr[b * n // parts]
                    for i in range((b + 1) * n // parts - 1, b * n // parts - 1, -1):
                        for s in range(indptr[i], indptr[i + 1]):
                            j = int(weights[src + s])
                            indices[work[n + j]] = i
                            work[n + j] -= 1
        for b in prange(parts):
            for s in range(b * nnz // parts, (b + 1) * nnz // parts):
                weights[s] = 1.0
    return nnz


_WRAPPERS = """
@njit(cache=True)
def proximity_auto_c(q, radius, work, indptr, indices, weights):
    return proximity_auto(q, radius, work, indptr, indices, weights)


@njit(cache=True)
def proximity_cell_list_c(q, radius, work, indptr, indices, weights):
    return proximity_cell_list(q, radius, work, indptr, indices, weights)


@njit(cache=True)
def proximity_grid_c(q, radius, work, indptr, indices, weights):
    return proximity_grid(q, radius, work, indptr, indices, weights)


@njit(cache=True)
def proximity_hashed_c(q, radius, work, indptr, indices, weights):
    return proximity_hashed(q, radius, work, indptr, indices, weights)


@njit(cache=True)
def proximity_dense_c(q, radius, indptr, indices, weights):
    return proximity_dense(q, radius, indptr, indices, weights)
"""

_KERNEL_NAMES = (
    "proximity_auto",
    "proximity_cell_list",
    "proximity_grid",
    "proximity_hashed",
    "proximity_dense",
)

_COMPILED: dict = {}


def _compiled(name: str):
    """The compiled version of a kernel of this module, cached on disk across processes.

    Built by :func:`l1coord.sim.codegen.compile_loop` (``cache=True``): a new
    process loads the machine code from Numba's cache instead of compiling.
    """
    if not _COMPILED:
        from ..sim.codegen import Kernel, compile_loop

        module = compile_loop(
            _WRAPPERS,
            {k: Kernel(func=globals()[k], role="neighbour search") for k in _KERNEL_NAMES},
            name="neighbors",
        )
        _COMPILED.update({k: getattr(module, k + "_c") for k in _KERNEL_NAMES})
    return _COMPILED[name]


def _dense_search(q, radius, work, indptr, indices, weights):
    """:func:`proximity_search` for fewer than :data:`CELL_LIST_CROSSOVER` agents: the
    dense loop, which :func:`proximity_auto` runs for them (``work`` unused).  An ideal
    network of such a group binds it instead of the shared search, so its module
    compiles only this loop."""
    return proximity_dense(q, radius, indptr, indices, weights)


def proximity_search(q, radius, work, indptr, indices, weights):
    """:func:`proximity_auto`, as one compiled function that every caller shares.

    Compiled code (an ideal network's graph kernel, or a kernel of the user's) calls the
    machine code of the compiled ``proximity_auto`` of this module's own cached module
    (``_compiled``) instead of compiling the search into itself, so the search is
    compiled once per machine and a loop that calls it compiles faster.  A caller loaded
    from Numba's cache in a new process builds that module (or loads it from the cache)
    first.  Plain Python runs the plain function.
    """
    return proximity_auto(q, radius, work, indptr, indices, weights)


@overload(proximity_search)
def _proximity_search_compiled(q, radius, work, indptr, indices, weights):
    from ..sim._extern import external

    # a caller loaded from the cache in a new process builds the search's module first
    load = functools.partial(_compiled, "proximity_auto")
    search = external(_compiled("proximity_auto"), load=load)

    def impl(q, radius, work, indptr, indices, weights):
        return search(q, radius, work, indptr, indices, weights)

    return impl


def proximity_neighbors(
    q, radius: float, method: str = "auto", compiled: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disk-graph CSR ``(indptr, indices, weights)`` of positions ``q`` (convenience wrapper).

    Parameters
    ----------
    q : (n, dim) array_like
        Positions, ``dim`` in 1..3.
    radius : float
        ``> 0``.
    method : {"auto", "cell", "grid", "hashed", "dense"}
        ``"cell"`` and ``"grid"`` are the same (the dense grid, hashed for
        widely spread agents); ``"hashed"`` forces the hashed list.
    compiled : bool
        Run the ``numba.njit`` kernels (default) or the plain-Python ones.
    """
    q = np.ascontiguousarray(as_array("q", q, ndim=2))
    if not 1 <= q.shape[1] <= 3:
        raise ValidationError(
            describe("q", "positions of shape (n, dim), dim in 1..3", f"shape {q.shape}")
        )
    radius = positive("radius", radius)
    names = {
        "auto": "proximity_auto",
        "cell": "proximity_cell_list",
        "grid": "proximity_grid",
        "hashed": "proximity_hashed",
        "dense": "proximity_dense",
    }
    if method not in names:
        raise ValidationError(describe("method", "one of " + ", ".join(map(repr, names)), method))
    n, dim = q.shape
    fn = _compiled(names[method]) if compiled else globals()[names[method]]
    work = np.zeros(cell_list_work_size(n, dim), dtype=np.int64)
    cap = max(16, 16 * n)
    while True:
        indptr = np.zeros(n + 1, dtype=np.int64)
        indices = np.zeros(cap, dtype=np.int64)
        weights = np.zeros(cap, dtype=np.float64)
        if method == "dense":
            nnz = fn(q, radius, indptr, indices, weights)
        else:
            nnz = fn(q, radius, work, indptr, indices, weights)
        if nnz <= cap:
            return indptr, indices[:nnz].copy(), weights[:nnz].copy()
        cap = int(nnz)
