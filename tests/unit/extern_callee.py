"""A compiled function that another module calls (tests/unit/test_extern.py)."""

import numpy as np
from numba import njit


@njit(cache=True)
def heavy(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += np.sin(a[i]) * b * a[i]
    if s > 1e300:
        raise ValueError("too big")
    return s, a


@njit(cache=True)
def light(a, b):
    # heavy's arguments and results, another function
    return a[0] * b, a
