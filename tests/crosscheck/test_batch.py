"""A batch of runs in one parallel compiled loop equals the runs done one by one."""

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.errors import ValidationError
from l1coord.models import LinearPlant
from l1coord.scenarios.ch2 import build_ch2
from l1coord.sim import simulate, simulate_batch


def _cases(seeds):
    spec = scenarios.make("ch2-mimo", T_s=1e-4, t_final=1.0)
    return [build_ch2(spec.sampled_values(s)) for s in seeds]


def test_batch_equals_single_runs_bit_for_bit():
    cases = _cases([1, 2, 3, 4, 5])
    batch = simulate_batch(cases, t_final=1.0, record_every=10, threads=2)
    for case, res in zip(cases, batch):
        single = simulate(*case, t_final=1.0, record_every=10)
        for name in ("x", "u", "sigma_hat", "y_des"):
            np.testing.assert_array_equal(res[name], single[name])
    assert batch[0].attrs["timing"]["batch_size"] == 5
    assert not np.array_equal(batch[0]["x"], batch[1]["x"])


def test_a_diverging_run_does_not_stop_the_batch():
    cases = _cases([1, 2])
    plant, ctrl, ref = cases[1]
    import dataclasses

    bad = (plant, dataclasses.replace(ctrl, B_m=np.diag([-1.0, 5.0])), ref)
    res = simulate_batch([cases[0], bad], t_final=2.0, record_every=10)
    assert res[0].ok and res[1].status.value == "diverged" and "diverged" in res[1].message


def test_batch_refuses_mixed_structures():
    cases = _cases([1])
    plant, ctrl, ref = cases[0]
    other = (LinearPlant(-np.eye(2), np.eye(2), output_index=(0, 1)), ctrl, ref)
    with pytest.raises(ValidationError, match="loop structure"):
        simulate_batch([cases[0], other], t_final=0.1)


def test_scenario_batch_runner_equals_runner():
    spec = scenarios.make("ch2-mimo", T_s=1e-4, t_final=0.5)
    batch = spec.batch_runner(spec, [3, 4], threads=1)
    for seed, out in zip([3, 4], batch):
        single = scenarios.run(spec, seed)
        assert out.metrics == single.metrics
        np.testing.assert_array_equal(out.dataset["x"].values, single.dataset["x"].values)
