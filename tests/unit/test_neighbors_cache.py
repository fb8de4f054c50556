"""The compiled neighbour search loads from Numba's on-disk cache in a new process."""

from __future__ import annotations

import subprocess
import sys

_SCRIPT = """
import numpy as np
from l1coord.cooperative import neighbors
q = np.random.default_rng(0).uniform(0, 30, (50, 2))
indptr, indices, _ = neighbors.proximity_neighbors(q, 8.4, "auto", compiled=True)
assert indptr[-1] == indices.size > 0
fn = neighbors._compiled("proximity_auto")
print(sum(fn.stats.cache_hits.values()), sum(fn.stats.cache_misses.values()))
"""


def test_compiled_neighbour_search_is_loaded_from_the_disk_cache():
    runs = [
        subprocess.run(
            [sys.executable, "-c", _SCRIPT], capture_output=True, text=True, check=True, timeout=900
        ).stdout.split()
        for _ in range(2)
    ]
    hits, misses = map(int, runs[1])
    # the first process compiled (or loaded); the second loads the machine code
    assert hits >= 1 and misses == 0, runs


def test_every_proximity_loop_calls_the_one_compiled_search():
    from l1coord.cooperative import FlockingAlgorithm1, FlockingAlgorithm2, neighbors
    from l1coord.cooperative.ideal import STEP_SOURCE, network_kernels
    from l1coord.sim.codegen import compile_loop

    search = neighbors._compiled("proximity_auto")
    modules = []
    for law in (FlockingAlgorithm1(), FlockingAlgorithm2()):
        kernels = network_kernels(law)
        assert kernels["neighbour_search"].func is search
        modules.append(compile_loop(STEP_SOURCE, kernels, name="ideal_shared_search"))
    assert modules[0] is not modules[1]
    # bound as it is in both loops, not copied: compiled once, loaded from the cache
    assert modules[0].neighbour_search is modules[1].neighbour_search is search


def test_a_compiled_kernel_must_come_from_a_generated_module():
    import pytest

    from l1coord.errors import ParameterTypeError
    from l1coord.sim.codegen import Kernel

    with pytest.raises(ParameterTypeError, match="neighbour search.*compile_loop"):
        Kernel(func=lambda q: q, role="neighbour search", compiled=True)
