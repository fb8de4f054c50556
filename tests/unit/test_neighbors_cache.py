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
