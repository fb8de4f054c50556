"""Compiled calls to a function compiled elsewhere (``l1coord.sim._extern.external``):
the same results and errors as a direct call, no copy of the callee in the caller, and
callers loaded from Numba's cache in a fresh process."""

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from numba import njit

SCRIPT = """
import numpy as np
import extern_callee, extern_caller

a = np.linspace(0.0, 1.0, 11)
s, _ = extern_callee.heavy(a, 2.0)
assert extern_caller.caller(a) == s + a[0] == extern_caller.direct(a)
try:
    extern_caller.caller(np.full(3, 1.5e300))
except ValueError as exc:
    assert str(exc) == "too big", exc
else:
    raise SystemExit("no error")
print(sum(extern_caller.caller.stats.cache_hits.values()))
"""


SEARCH = """
import numpy as np
import extern_search
from l1coord.cooperative.neighbors import cell_list_work_size, proximity_neighbors

q = np.random.default_rng(3).uniform(0.0, 10.0, size=(200, 2))
indptr, indices = np.zeros(201, np.int64), np.zeros(40_000, np.int64)
work = np.zeros(cell_list_work_size(200, 2), np.int64)
nnz = extern_search.search(q, 1.5, work, indptr, indices, np.zeros(40_000))
ref = proximity_neighbors(q, 1.5)
assert nnz == ref[0][-1] > 200, nnz
np.testing.assert_array_equal(indptr, ref[0])
np.testing.assert_array_equal(indices[:nnz], ref[1])
print(sum(extern_search.search.stats.cache_hits.values()))
"""

# a caller compiled here beside one loaded from the cache, for another callee of the
# same argument types: each calls its own
TWO = """
import sys
import numpy as np
import extern_callee, extern_caller

a = np.linspace(0.0, 1.0, 11)
if sys.argv[1] == "second":
    assert extern_caller.caller_light(a) == 2.0 * a[0] + a[0]
    assert sum(extern_caller.caller_light.stats.cache_misses.values()) == 1
s, _ = extern_callee.heavy(a, 2.0)
assert extern_caller.caller(a) == s + a[0]
print(sum(extern_caller.caller.stats.cache_hits.values()))
"""

# the same for two ideal networks of the same argument types: consensus loaded from the
# cache after a flock compiled in the process runs its own law
IDEAL = """
import sys
import numpy as np
from l1coord.cooperative import Consensus, FlockingAlgorithm1, simulate_ideal
from l1coord.graphs import ProximityTopology, cycle

rng = np.random.default_rng(20)
q0 = rng.uniform(0.0, 8.0, size=(6, 2))
p0 = rng.normal(size=(6, 2))
if sys.argv[1] == "second":
    law = FlockingAlgorithm1()
    top = ProximityTopology(law.proximity_radius)
    simulate_ideal(law, q0, p0, topology=top, t_final=0.1, h=0.01)
kw = dict(topology=cycle(6), t_final=0.5, h=0.01)
a = simulate_ideal(Consensus(1.0), q0, p0, compiled=True, **kw)
b = simulate_ideal(Consensus(1.0), q0, p0, compiled=False, **kw)
np.testing.assert_allclose(a.q, b.q, rtol=1e-12, atol=1e-12)
print(1 if sys.argv[1] == "second" else 0)
"""

HERE = pathlib.Path(__file__).resolve().parent


def _run(cache, script=SCRIPT, first=HERE, *args, env=None):
    path = os.pathsep.join(filter(None, [str(first), str(HERE), os.environ.get("PYTHONPATH")]))
    env = dict(os.environ, PYTHONPATH=path, **(env or {}))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out = subprocess.run(
        [sys.executable, "-c", script, *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


def test_a_caller_loaded_from_the_cache_calls_the_callee_of_its_process(tmp_path):
    cache = tmp_path / "cache"
    assert _run(cache) == 0  # compiled
    assert _run(cache) == 1  # loaded: the call is resolved before its code runs


def test_callers_of_two_callees_of_the_same_types_each_call_their_own(tmp_path):
    # a compiled call kept as a function of its own in a caller's code would be merged by
    # the machine-code linker with any other of its name: each callee's call has its own
    cache = tmp_path / "cache"
    assert _run(cache, TWO, HERE, "first") == 0
    assert _run(cache, TWO, HERE, "second") == 1


def test_ideal_networks_compiled_and_cached_in_one_process_each_run_their_own_law(tmp_path):
    loops = {"L1COORD_CACHE_DIR": str(tmp_path / "loops")}
    assert _run(tmp_path / "cache", IDEAL, HERE, "first", env=loops) == 0
    assert _run(tmp_path / "cache", IDEAL, HERE, "second", env=loops) == 1


def test_a_users_cached_caller_of_the_search_builds_the_searchs_module_when_loaded(tmp_path):
    # the second process loads the caller from the cache before anything has built the
    # search's own module: the call's resolution builds (loads) it.  The caller is a copy
    # at a new path (a new entry in the suite's cache, which holds the search already)
    (tmp_path / "extern_search.py").write_text((HERE / "extern_search.py").read_text())
    assert _run(None, SEARCH, tmp_path) == 0
    assert _run(None, SEARCH, tmp_path) == 1


def test_the_caller_holds_no_copy_of_the_callee_and_plain_python_calls_it():
    sys.path.insert(0, str(HERE))
    try:
        import extern_callee
        import extern_caller

        a = np.linspace(0.0, 1.0, 5)
        assert extern_caller.caller(a) == extern_caller.direct(a)
        # the direct call links the callee's code into its own; the external one only
        # declares it (np.sin is the callee's, the caller's own code calls nothing else).
        # Fresh compilations, whatever the cache holds
        own, linked = (njit(f.py_func) for f in (extern_caller.caller, extern_caller.direct))
        assert own(a) == linked(a) == extern_caller.caller(a)
        assert "llvm.sin" in linked.overloads[linked.signatures[0]].library.get_llvm_str()
        assert "llvm.sin" not in own.overloads[own.signatures[0]].library.get_llvm_str()
        # plain Python: the returned function calls the dispatcher
        assert extern_caller.heavy.__wrapped__ is extern_callee.heavy
        s, arr = extern_caller.heavy(a, 2.0)
        assert s == extern_callee.heavy(a, 2.0)[0] and arr is a
    finally:
        sys.path.remove(str(HERE))


def test_a_caller_whose_callee_module_is_gone_gets_a_named_error():
    from l1coord.errors import CompilationError
    from l1coord.sim._extern import _reload

    with pytest.raises(CompilationError, match="'f' of the loop module 'nowhere_mod'"):
        _reload("nowhere_mod", "f", ())
