"""SimulationResult (xarray, atomic save, record) and the scenario registry (seeds, overrides)."""

import numpy as np
import pytest
import xarray as xr

from l1coord import scenarios
from l1coord.errors import UnknownNameError
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Ch2MimoPlant
from l1coord.references import Sinusoid
from l1coord.sim import simulate
from l1coord.sim.result import atomic_write


@pytest.fixture(scope="module")
def run():
    ctrl = L1OutputFeedback(
        A_m=-100 * np.eye(2), B_m=np.diag([1.0, 5.0]), W=-np.eye(2), k=80.0, T_s=1e-4
    )
    return (
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=0.5, record_every=1),
        simulate(Ch2MimoPlant(), ctrl, Sinusoid(), t_final=0.5, record_every=7),
    )


def test_record_every_keeps_every_nth_sample(run):
    full, sparse = run
    assert full.time.size == 5001
    np.testing.assert_array_equal(sparse.time, full.time[::7])
    np.testing.assert_array_equal(sparse["x"], full["x"][::7])
    np.testing.assert_array_equal(sparse["sigma_hat"], full["sigma_hat"][::7])


def test_to_xarray_names_dimensions_and_units(run):
    ds = run[0].to_xarray()
    assert ds["x"].dims == ("time", "state") and ds["y"].dims == ("time", "output")
    assert ds["u"].dims == ("time", "input") and ds["eta"].dims == ("time", "filter_state")
    assert ds["time"].attrs["units"] == "s"
    assert all("units" in ds[v].attrs for v in ds.data_vars)
    assert ds.attrs["status"] == "success"


def test_unknown_signal_suggests_a_name(run):
    with pytest.raises(UnknownNameError, match="did you mean 'sigma_hat'"):
        run[0]["sigma_hatt"]


def test_save_roundtrip_and_atomicity(run, tmp_path):
    path = tmp_path / "r.nc"
    run[0].save(path)
    back = xr.open_dataset(path)
    try:
        np.testing.assert_array_equal(back["y"].values, run[0]["y"])
    finally:
        back.close()

    def failing_writer(tmp):
        with open(tmp, "w") as fh:
            fh.write("half")
        raise RuntimeError("interrupted")

    target = tmp_path / "never.nc"
    with pytest.raises(RuntimeError):
        atomic_write(target, failing_writer)
    assert not target.exists() and list(tmp_path.iterdir()) == [path]


def test_same_seed_is_bit_identical_and_seeds_differ():
    spec = scenarios.make("ch2-mimo", t_final=0.3, T_s=1e-4)
    a = scenarios.run(spec, seed=11)
    b = scenarios.run(spec, seed=11)
    c = scenarios.run(spec, seed=12)
    nominal = scenarios.run(spec)
    np.testing.assert_array_equal(a.dataset["x"].values, b.dataset["x"].values)
    assert a.metrics["sampled_parameters"] == b.metrics["sampled_parameters"]
    assert a.metrics["sampled_parameters"] != c.metrics["sampled_parameters"]
    assert nominal.metrics["sampled_parameters"] == {"c1": 5.0, "c2": 0.1, "c3": 0.3, "c4": 0.5}
    for u in spec.uncertain:
        assert u.low <= a.metrics["sampled_parameters"][u.name] <= u.high


def test_overrides_are_typed_and_the_original_is_unchanged():
    base = scenarios.get("ch2-mimo")
    spec = scenarios.make("ch2-mimo", k="160", b_m="2,5", record_every="5")
    assert spec["k"] == 160.0 and spec["b_m"] == (2.0, 5.0) and spec["record_every"] == 5
    assert base["k"] == 80.0
    desc = spec.describe()
    assert desc["chapter"] == "2.4" and "2.4.1" in desc["figures"]
    assert "record_every" in desc["our_choice"]
