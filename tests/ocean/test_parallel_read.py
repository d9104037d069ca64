import numpy as np
import pytest
import xarray as xr

from auvplan.ocean.parallel_read import member_blocks, read_members


@pytest.mark.parametrize(("n", "chunk", "workers", "expected"), [
    (64, 32, 2, [(0, 32), (32, 64)]),
    (64, 32, 8, [(0, 32), (32, 64)]),          # never more blocks than stored chunks
    (10, 3, 2, [(0, 6), (6, 10)]),             # cut at chunk multiples, the last block short
    (10, 10, 4, [(0, 10)]),
    (5, 1, 2, [(0, 3), (3, 5)]),
])
def test_member_blocks_cover_the_members_at_chunk_boundaries(n, chunk, workers, expected):
    assert member_blocks(n, chunk, workers) == expected


def ensemble_file(tmp_path, encoding):
    rng = np.random.default_rng(0)
    temp = rng.normal(12, 2, (6, 3, 4, 5, 5)).astype(np.float32)
    temp[:, :, -1, 0, 0] = np.nan  # a land cell: the fill value must come back as NaN
    ds = xr.Dataset({"temp": (("time", "member", "depth", "lat", "lon"), temp.transpose(1, 0, 2, 3, 4)),
                     "u": (("member", "time", "depth", "lat", "lon"), rng.normal(0, 0.2, temp.shape))})
    path = tmp_path / "ensemble.nc"
    ds.to_netcdf(path, encoding={name: encoding(ds[name]) for name in ds.data_vars})
    return path


@pytest.mark.parametrize("packed", [False, True])
def test_parallel_read_equals_the_serial_decoded_read(tmp_path, packed):
    def encoding(var):
        chunks = tuple(1 if d == "member" else n for d, n in var.sizes.items())
        extra = {"dtype": "int16", "scale_factor": 0.001, "add_offset": 10.0, "_FillValue": -32768} if packed else {}
        return {"zlib": True, "complevel": 1, "chunksizes": chunks, **extra}

    path = ensemble_file(tmp_path, encoding)
    with xr.open_dataset(path, decode_times=False) as ds:
        ds = ds.isel(member=slice(0, 5))  # a leading slice of the members
        got = read_members(path, ds, ["temp", "u"], "member", workers=2, min_bytes=0)
        for name in ("temp", "u"):
            expected = ds[name].transpose("member", ...).values
            assert got[name].dtype == expected.dtype and got[name].shape == expected.shape
            np.testing.assert_array_equal(got[name], expected)
    assert np.isnan(got["temp"][:, :, -1, 0, 0]).all()


def test_an_uncompressed_file_is_read_serially(tmp_path, monkeypatch):
    path = ensemble_file(tmp_path, lambda var: {})
    monkeypatch.setattr("auvplan.ocean.parallel_read.ProcessPoolExecutor", None)  # would fail if used
    with xr.open_dataset(path, decode_times=False) as ds:
        got = read_members(path, ds, ["temp"], "member", workers=2, min_bytes=0)
        np.testing.assert_array_equal(got["temp"], ds.temp.transpose("member", ...).values)
