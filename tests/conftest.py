"""Test configuration: one shared Numba cache directory for the whole suite.

Numba reads NUMBA_CACHE_DIR when it is first imported, so this runs before any
l1coord import.  Subprocesses started by tests inherit the same variables.
"""

import os
import pathlib

_ROOT = pathlib.Path(__file__).resolve().parent.parent
_CACHE = pathlib.Path(os.environ.get("L1COORD_TEST_CACHE", _ROOT / ".numba_cache"))
os.environ.setdefault("NUMBA_CACHE_DIR", str(_CACHE / "numba"))
os.environ.setdefault("L1COORD_CACHE_DIR", str(_CACHE / "loops"))
os.environ.setdefault("MPLBACKEND", "Agg")
# small dense matrices (matrix exponentials of 2x2..10x10) are far faster single-threaded
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Property tests explore new examples locally; in CI they replay a fixed sequence, so a
# submission's result does not depend on the draw.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
