"""Calls to :mod:`extern_callee`, external and direct (tests/unit/test_extern.py)."""

import extern_callee
from numba import njit

from l1coord.sim._extern import external

heavy = external(extern_callee.heavy)


@njit(cache=True)
def caller(a):
    s, arr = heavy(a, 2.0)
    return s + arr[0]


@njit(cache=True)
def direct(a):
    s, arr = extern_callee.heavy(a, 2.0)
    return s + arr[0]


light = external(extern_callee.light)


@njit(cache=True)
def caller_light(a):
    s, arr = light(a, 2.0)
    return s + arr[0]
