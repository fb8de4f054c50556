"""result.nc: large variables compressed in chunks, read back exactly; small ones stored plain."""

import numpy as np
import xarray as xr

from l1coord.scenarios import outputs


def _dataset():
    rng = np.random.default_rng(5)
    q = rng.normal(size=(3, 100, 50, 2)).cumsum(axis=1)  # 240 kB: compressed below
    sigma = np.full(q.shape, np.nan)  # NaN for trackers without an estimate
    sigma[0] = rng.normal(size=q.shape[1:])
    return xr.Dataset(
        {
            "q": (("tracker", "time", "agent", "axis"), q),
            "sigma_hat": (("tracker", "time", "agent", "axis"), sigma),
            "small": (("time",), rng.normal(size=100)),
        },
        coords={"tracker": ["l1", "nominal", "mrac"], "time": np.linspace(0, 1, 100)},
    )


def test_large_variables_round_trip_compressed_in_bounded_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(outputs, "COMPRESS_BYTES", 100_000)
    monkeypatch.setattr(outputs, "CHUNK_BYTES", 16_384)
    ds = _dataset()
    enc = outputs.netcdf_encoding(ds)
    assert set(enc) == {"q", "sigma_hat"}
    plain = tmp_path / "plain.nc"
    ds.to_netcdf(plain, engine="netcdf4")
    path = outputs.write_dataset(ds, tmp_path / "result.nc")
    assert path.stat().st_size < 0.8 * plain.stat().st_size  # the NaN block compresses away
    with xr.open_dataset(path) as back:
        for name in ds.data_vars:
            np.testing.assert_array_equal(back[name].values, ds[name].values)  # lossless
        for name in ("q", "sigma_hat"):
            e = back[name].encoding
            assert e["zlib"] and e["shuffle"] and e["complevel"] == 1
            chunks = e["chunksizes"]
            nbytes = 8 * int(np.prod(chunks))
            # whole rows of (agent, axis), one tracker, as many times as fit the bound
            assert chunks[0] == 1 and chunks[2:] == ds[name].shape[2:]
            assert nbytes <= 16_384 < nbytes + 8 * int(np.prod(chunks[2:]))
        assert not back["small"].encoding.get("zlib", False)
        assert back["small"].encoding.get("chunksizes") is None


def test_default_threshold_keeps_run_sized_variables_plain():
    ds = _dataset()
    assert outputs.netcdf_encoding(ds) == {}
    big = xr.Dataset({"x": (("time", "agent"), np.zeros((2000, 5000)))})  # 80 MB
    (enc,) = outputs.netcdf_encoding(big).values()
    assert enc["chunksizes"][1] == 5000
    assert 8 * 5000 * enc["chunksizes"][0] <= outputs.CHUNK_BYTES
