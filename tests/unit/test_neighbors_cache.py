"""The compiled neighbour search, alone and inside a proximity ideal network, loads from
Numba's on-disk cache in a new process."""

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


_IDEAL_SCRIPT = """
import numpy as np
from l1coord.cooperative import FlockingAlgorithm2, simulate_ideal
from l1coord.cooperative.ideal import compiled_integrator
from l1coord.graphs import ProximityTopology
law = FlockingAlgorithm2()
q0 = np.random.default_rng(1).uniform(-12, 12, (40, 2))
for skin in (0.0, 0.3 * law.proximity_radius):
    top = ProximityTopology(radius=law.proximity_radius, skin=skin)
    res = simulate_ideal(law, q0, np.zeros((40, 2)), topology=top, t_final=0.05, h=1e-3)
    assert res.status == "success", res.message
    fn = compiled_integrator(law, skin)
    print(sum(fn.stats.cache_hits.values()), sum(fn.stats.cache_misses.values()), res.q[-1].sum())
"""


def test_a_proximity_ideal_network_loads_in_a_new_process_with_the_shared_search():
    # the ideal network calls the neighbour search's own compiled module (40 agents: the
    # cell list), so a new process must load that module before the network's code
    runs = [
        subprocess.run(
            [sys.executable, "-c", _IDEAL_SCRIPT],
            capture_output=True,
            text=True,
            timeout=900,
        )
        for _ in range(2)
    ]
    for proc in runs:
        assert proc.returncode == 0, proc.stderr[-3000:]
    first, second = (proc.stdout.split("\n")[:2] for proc in runs)
    for a, b in zip(first, second):
        hits, misses, total = b.split()
        assert int(hits) >= 1 and int(misses) == 0, runs[1].stdout
        assert total == a.split()[2]  # the same run


_FIXED_SCRIPT = """
from l1coord.cooperative import Consensus, FlockingAlgorithm1, neighbors
from l1coord.cooperative.ideal import network_kernels, network_module
network_module(network_kernels(Consensus(1.0)))
print(len(neighbors._COMPILED))
network_module(network_kernels(FlockingAlgorithm1()))
print(len(neighbors._COMPILED))
"""


def test_only_a_proximity_network_loads_the_neighbour_search():
    # a law on a fixed graph never searches: its network's module does not load (or, the
    # first time, generate) the search's module; a proximity law's module does
    proc = subprocess.run(
        [sys.executable, "-c", _FIXED_SCRIPT], capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    fixed, proximity = map(int, proc.stdout.split())
    assert fixed == 0 and proximity > 0, proc.stdout
