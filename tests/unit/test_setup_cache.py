"""Setting up thousands of agents: value-keyed matrix exponentials and per-function sources."""

import numpy as np
import pytest
import scipy.linalg

from l1coord.framework import L1Tracker, NominalTracker
from l1coord.framework.core import _check_one_structure, _controller_keys, _packs
from l1coord.lti import expm, zoh_matrices
from l1coord.models.agents import NonAffineAgent, heterogeneous
from l1coord.sim import codegen


def test_expm_is_scipys_remembered_by_value_and_read_only():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(4, 4))
    a = expm(M)
    np.testing.assert_array_equal(a, scipy.linalg.expm(M))
    assert expm(M.copy()) is a  # equal values: the same result
    b = expm(M + 1e-12)
    assert b is not a and not np.array_equal(a, b)
    with pytest.raises(ValueError):
        a[0, 0] = 1.0
    Ad, Bd = zoh_matrices(-2.0 * np.eye(2), np.eye(2), 0.1)
    np.testing.assert_allclose(Ad, np.exp(-0.2) * np.eye(2), rtol=1e-14)
    np.testing.assert_allclose(Bd, (1 - np.exp(-0.2)) / 2.0 * np.eye(2), rtol=1e-13)
    Ad[0, 0] = 5.0  # the returned blocks are the caller's copies
    assert zoh_matrices(-2.0 * np.eye(2), np.eye(2), 0.1)[0][0, 0] != 5.0


@pytest.mark.parametrize("tracker", [L1Tracker(T_s=1e-3), NominalTracker()])
def test_packs_and_structure_check_of_many_controllers(tracker):
    agents = heterogeneous(NonAffineAgent(), 40, seed=1)
    cs = [tracker.controller_for(a) for a in agents]
    direct = np.stack([np.asarray(c.pack(1e-3), float) for c in cs])
    np.testing.assert_array_equal(_packs(cs, 1e-3), direct)
    keys = _controller_keys(cs)
    assert len(keys) == 40 and keys[0] == _controller_keys([cs[0]])[0]
    # equal controllers share a key, and a repeated one is packed identically
    same = _controller_keys([cs[3], tracker.controller_for(agents[3])])
    assert same[0] == same[1] and same[0] != keys[4]
    before = codegen._source_of.cache_info().hits
    _check_one_structure(cs)
    assert codegen._source_of.cache_info().hits > before  # sources read once, then reused
