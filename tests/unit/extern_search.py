"""A user's compiled function that calls the library's shared neighbour search
(tests/unit/test_extern.py)."""

from numba import njit

from l1coord.cooperative.neighbors import proximity_search


@njit(cache=True)
def search(q, radius, work, indptr, indices, weights):
    return proximity_search(q, radius, work, indptr, indices, weights)
