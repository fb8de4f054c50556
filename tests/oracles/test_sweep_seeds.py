"""Monte Carlo seeds of a sweep against the documented ``SeedSequence`` formula.

``seeds=n``, ``base_seed=b`` run the seeds
``s_i = SeedSequence(b).spawn(n)[i].generate_state(1, uint64)[0] >> 1``
(:mod:`l1coord.sweeps.spec`).  The spawned child ``i`` is the sequence of the
same entropy with ``spawn_key = (i,)`` (NumPy's definition of ``spawn``); the
test derives the seeds that way, independently of the library's code path,
and checks them where a user meets them: the list, the ``seed`` coordinate of
the result, and the stored metrics, which must equal a plain scenario run with
that seed.
"""

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.sweeps import SweepSpec, run_sweep, sweep_seeds


def documented_seeds(n, base_seed):
    out = []
    for i in range(n):
        child = np.random.SeedSequence(entropy=base_seed, spawn_key=(i,))
        word = int(child.generate_state(1, dtype=np.uint64)[0])
        out.append(word >> 1)
    return out


@pytest.mark.parametrize("base_seed", [0, 1, 7, 2**40 + 3])
def test_seed_list_is_the_documented_formula(base_seed):
    expected = documented_seeds(9, base_seed)
    assert sweep_seeds(9, base_seed=base_seed) == expected
    assert SweepSpec("ch2-mimo", seeds=9, base_seed=base_seed).seed_list() == expected
    np.testing.assert_array_equal(
        SweepSpec("ch2-mimo", seeds=9, base_seed=base_seed).seed_coordinate(), expected
    )


@pytest.mark.parametrize("batch_size", [1, 2], ids=["one-by-one", "batched"])
def test_stored_runs_use_the_documented_seeds(tmp_path, batch_size):
    params = {"t_final": 0.2, "T_s": 1e-3}
    sw = SweepSpec("ch2-mimo", grid={"k": [40]}, seeds=2, base_seed=11, params=params)
    ds = run_sweep(sw, tmp_path, executor="serial", batch_size=batch_size).dataset
    expected = documented_seeds(2, 11)
    np.testing.assert_array_equal(ds.seed.values, expected)
    name = "max_abs_y_minus_y_des_after_transient"
    for seed in expected:
        out = scenarios.run(scenarios.make("ch2-mimo", k=40, **params), seed)
        got = ds.sel(k=40.0, seed=seed)
        np.testing.assert_array_equal(got[name].values, out.metrics[name])
        assert float(got["sampled_parameters.c1"]) == out.metrics["sampled_parameters"]["c1"]
    # the seeds make a difference: two seeds, two sampled plants
    c1 = ds["sampled_parameters.c1"].values.ravel()
    assert c1[0] != c1[1]
