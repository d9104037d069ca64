import json
import warnings

import numpy as np
import pytest
import xarray as xr

from auvplan.contracts import validate_field
from auvplan.errors import InputError, OutputError
from auvplan.files import sha256
from auvplan.steps import prep
from auvplan.steps.prep import PrepOptions
from tests.conftest import DATA, TINY, hycom_like


@pytest.fixture(scope="module")
def tiny_field(tiny_ocean_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("field") / "field.nc"
    prep.run(tiny_ocean_dir / "forecast.nc", out, currents=tiny_ocean_dir / "currents.nc")
    return xr.open_dataset(out), out


def test_field_from_the_synthetic_forecast(tiny_field, tiny_ocean_dir):
    field, path = tiny_field
    validate_field(field, path)
    forecast = xr.open_dataset(tiny_ocean_dir / "forecast.nc")
    decoded = forecast.t.where(forecast.t != -10.0)
    np.testing.assert_array_equal(field.temp.values[::2], decoded.values.astype(np.float32))  # exact at the forecast frames
    assert (field.mask.values == np.isfinite(decoded.values).all(axis=0)).all()


def test_regridded_currents_match_the_currents_of_the_forecast(tiny_field, tiny_ocean_dir):
    field, _ = tiny_field
    currents = xr.open_dataset(tiny_ocean_dir / "currents.nc").rename(latitude="lat", longitude="lon")
    # the 1/10° currents, sampled at the field's cell centres and frames, are what the regrid must give
    reference = currents.u.interp(lat=field.lat, lon=field.lon).interp(time=field.time)
    water = field.mask.values.astype(bool)
    error = np.abs(field.u.values - reference.values)[:, water]
    assert np.nanmax(error) < 0.05 and np.nanmean(error) < 0.01


def test_provenance_hashes_the_inputs(tiny_field, tiny_ocean_dir):
    field, _ = tiny_field
    assert field.attrs["input_forecast_sha256"] == sha256(tiny_ocean_dir / "forecast.nc")
    assert field.attrs["input_currents_sha256"] == sha256(tiny_ocean_dir / "currents.nc")
    assert json.loads(field.attrs["auvplan_options"])["frames"] == 21


def test_real_glorys_file_prepares_with_its_own_velocities(tmp_path, caplog):
    out = tmp_path / "field.nc"
    field = prep.run(DATA / "glorys_na_2012.nc", out)
    assert {"u", "v"} <= set(field.data_vars) and field.sizes["time"] == 21
    assert np.all(np.diff(field.lat.values) > 0)
    assert "valid_min/valid_max" in caplog.text and "blends of two distant states" in caplog.text


def test_cubic_and_custom_frames(tiny_ocean_dir, tmp_path):
    field = prep.run(tiny_ocean_dir / "forecast.nc", tmp_path / "f.nc", options=PrepOptions(frames=11, interval="12h", time_method="cubic"))
    assert field.sizes["time"] == 11 and "u" not in field


def test_output_may_not_replace_an_input(tiny_ocean_dir, tmp_path):
    forecast = tmp_path / "forecast.nc"
    forecast.write_bytes((tiny_ocean_dir / "forecast.nc").read_bytes())
    with pytest.raises(OutputError, match="is also the forecast input"):
        prep.run(forecast, forecast, overwrite=True)


def test_non_overlapping_currents_are_refused(tiny_ocean_dir, tmp_path):
    moved = xr.open_dataset(tiny_ocean_dir / "currents.nc").load()
    moved = moved.assign_coords(longitude=moved.longitude + 20.0)
    moved.to_netcdf(tmp_path / "far.nc")
    with pytest.raises(InputError, match="do not overlap"):
        prep.run(tiny_ocean_dir / "forecast.nc", tmp_path / "f.nc", currents=tmp_path / "far.nc")
    assert not (tmp_path / "f.nc").exists()


def test_dask_prep_on_a_cluster_equals_the_in_memory_field(tiny_field, tiny_ocean_dir, tmp_path, dask_client):
    field, _ = tiny_field
    out = tmp_path / "dask.nc"
    prep.run(tiny_ocean_dir / "forecast.nc", out, currents=tiny_ocean_dir / "currents.nc", chunks={"lat": 6, "lon": 7, "depth": 4})
    blocked = xr.open_dataset(out)
    assert json.loads(blocked.attrs["auvplan_options"])["chunks"] == {"lat": 6, "lon": 7, "depth": 4}
    for name in field.data_vars:
        np.testing.assert_array_equal(blocked[name].values, field[name].values, err_msg=name)


def test_several_forecast_files_make_the_field_of_one(tiny_field, tiny_ocean_dir, tmp_path):
    field, _ = tiny_field
    forecast = xr.open_dataset(tiny_ocean_dir / "forecast.nc", decode_times=False)
    parts = [tmp_path / "part0.nc", tmp_path / "part1.nc"]
    forecast.isel(time=slice(0, 6)).to_netcdf(parts[0])
    forecast.isel(time=slice(6, None)).to_netcdf(parts[1])
    for chunks in (None, {"lat": 6}):
        out = tmp_path / f"parts{chunks is None}.nc"
        prep.run(parts, out, currents=tiny_ocean_dir / "currents.nc", chunks=chunks)
        combined = xr.open_dataset(out)
        assert {"input_forecast_0_sha256", "input_forecast_1_sha256"} <= set(combined.attrs)
        for name in ("temp", "dtemp_rg", "u"):
            np.testing.assert_array_equal(combined[name].values, field[name].values, err_msg=name)


def test_rankgauss_sample_takes_the_same_cells_from_memory_and_dask():
    from dask import array as dask_array

    from auvplan.ocean.field import rankgauss_sample

    values = np.random.default_rng(0).normal(size=(4, 3, 5, 6))
    mask = np.random.default_rng(1).random((3, 5, 6)) > 0.3
    full = rankgauss_sample(values, mask, cap=10**6)
    assert np.array_equal(np.sort(full.ravel()), np.sort(values[:, mask].ravel()))
    cells = np.flatnonzero(mask)
    step = int(np.ceil(4 * cells.size / 20))  # every step-th water cell, all 4 frames: at most 20 values
    few = rankgauss_sample(values, mask, cap=20)
    lazy = rankgauss_sample(dask_array.from_array(values, chunks=(2, 2, 2, 3)), mask, cap=20)
    assert few.size == 4 * cells[::step].size <= 20
    assert np.array_equal(np.sort(few.ravel()), np.sort(values.reshape(4, -1)[:, cells[::step]].ravel()))
    assert np.array_equal(np.sort(few.ravel()), np.sort(lazy.ravel()))


def test_the_cli_runs_on_a_running_scheduler(tiny_field, tiny_ocean_dir, tmp_path, dask_client):
    from typer.testing import CliRunner

    from auvplan.cli import app

    field, _ = tiny_field
    out = tmp_path / "scheduler.nc"
    result = CliRunner().invoke(app, ["prep", str(tiny_ocean_dir / "forecast.nc"), "--currents", str(tiny_ocean_dir / "currents.nc"),
                                      "-o", str(out), "--scheduler", dask_client.scheduler.address])
    assert result.exit_code == 0, result.output
    assert json.loads(xr.open_dataset(out).attrs["auvplan_options"])["chunks"] == {"depth": "auto", "lat": "auto", "lon": "auto"}
    np.testing.assert_array_equal(xr.open_dataset(out).dtemp_rg.values, field.dtemp_rg.values)


def test_ensemble_adds_the_info_tables(tiny_ocean_dir, tmp_path):
    ocean = tiny_ocean_dir
    field = prep.run(ocean / "forecast.nc", tmp_path / "field.nc", currents=ocean / "currents.nc", ensemble=ocean / "ensemble.nc")
    validate_field(xr.open_dataset(tmp_path / "field.nc"), "field.nc")
    assert field.sizes["mode"] == TINY.members - 1 and field["info_gain"].attrs["members"] == TINY.members
    water = field["mask"].values.astype(bool)
    assert np.all(field["info_gain"].values[:, water] >= 0) and np.nanmax(field["info_gain"].values) > 0
    assert np.isnan(field["info_gain"].values[:, ~water]).all()


@pytest.mark.parametrize("damage, message", [
    (lambda e: e.isel(member=slice(0, 1)), "at least 2"),
    (lambda e: e.assign_coords(lon=e.lon + 0.25), "lon grid"),
    (lambda e: e.isel(time=slice(0, 12)), "has no frame at"),
    (lambda e: e.isel(member=0, drop=True), "no member dimension"),
])
def test_a_bad_ensemble_is_one_line_exit_2_and_nothing_written(tiny_ocean_dir, tmp_path, damage, message):
    from typer.testing import CliRunner

    from auvplan.cli import app

    bad = tmp_path / "ensemble.nc"
    with xr.open_dataset(tiny_ocean_dir / "ensemble.nc") as ensemble:
        damage(ensemble.load()).to_netcdf(bad)
    out = tmp_path / "field.nc"
    result = CliRunner().invoke(app, ["prep", str(tiny_ocean_dir / "forecast.nc"), "--currents", str(tiny_ocean_dir / "currents.nc"),
                                      "--ensemble", str(bad), "-o", str(out)])
    assert result.exit_code == 2 and message in result.output and len(result.output.strip().splitlines()) == 1, result.output
    assert not out.exists()


def test_a_large_forecast_is_prepped_in_blocks_with_the_in_memory_numbers(tiny_field, tiny_ocean_dir, tmp_path, monkeypatch):
    field, _ = tiny_field
    monkeypatch.setattr(prep, "AUTO_BLOCK_VALUES", 100)  # the tiny forecast counts as large
    monkeypatch.setattr(prep, "AUTO_BLOCKS", {"lat": 6, "lon": 7})
    out = tmp_path / "auto.nc"
    prep.run(tiny_ocean_dir / "forecast.nc", out, currents=tiny_ocean_dir / "currents.nc")
    blocked = xr.open_dataset(out)
    assert json.loads(blocked.attrs["auvplan_options"])["chunks"] == {"lat": 6, "lon": 7}  # bounded memory, recorded
    for name in field.data_vars:
        np.testing.assert_array_equal(blocked[name].values, field[name].values, err_msg=name)


def test_a_hycom_subset_is_prepped_by_the_cli_and_the_api(tmp_path):
    """HYCOM's tau ("hours since analysis") stays a number; the field is the same from the command line and from Python,
    with the dataset opened by xarray undecoded (xarray itself cannot decode tau)."""
    from typer.testing import CliRunner

    import auvplan
    from auvplan.cli import app

    path = hycom_like(tmp_path / "hycom.nc")
    out = tmp_path / "field.nc"
    result = CliRunner().invoke(app, ["prep", str(path), "-o", str(out), "--frames", "3", "--interval", "3h"])
    assert result.exit_code == 0, result.output
    written = xr.open_dataset(out)
    validate_field(written, out)
    np.testing.assert_array_equal(written.time.values, np.array(["2020-07-01T00", "2020-07-01T03", "2020-07-01T06"], "datetime64[ns]"))
    field = auvplan.prepare(xr.open_dataset(path, decode_times=False), frames=3, interval="3h")
    np.testing.assert_array_equal(written.temp.values, field.temp.values.astype(np.float32))
    np.testing.assert_array_equal(written.lon.values, [-116.0, -115.5, -115.0, -114.5, -114.0])


def test_a_zarr_forecast_gives_the_field_of_its_netcdf(tiny_field, tiny_ocean_dir, tmp_path):
    pytest.importorskip("zarr", reason="zarr is the zarr extra")
    field, _ = tiny_field
    store = tmp_path / "forecast.zarr"
    with warnings.catch_warnings():  # zarr 3: "consolidated metadata is not part of the Zarr format 3 specification"
        warnings.simplefilter("ignore", UserWarning)
        xr.open_dataset(tiny_ocean_dir / "forecast.nc", decode_times=False).to_zarr(store)
    out = tmp_path / "field.nc"
    prep.run(store, out, currents=tiny_ocean_dir / "currents.nc")
    written = xr.open_dataset(out)
    for name in field.data_vars:
        np.testing.assert_array_equal(written[name].values, field[name].values, err_msg=name)
    assert written.attrs["input_forecast"] == store.name and len(written.attrs["input_forecast_sha256"]) == 64


def test_a_zarr_store_without_zarr_is_refused_naming_the_extra(tmp_path, monkeypatch):
    import sys

    from typer.testing import CliRunner

    from auvplan.cli import app

    store = tmp_path / "forecast.zarr"
    store.mkdir()
    (store / ".zgroup").write_text('{"zarr_format": 2}')
    monkeypatch.setitem(sys.modules, "zarr", None)  # as if it were not installed: `import zarr` raises ImportError
    result = CliRunner().invoke(app, ["prep", str(store), "-o", str(tmp_path / "field.nc")])
    assert result.exit_code == 2
    assert result.output.strip() == f"error: {store}: is a Zarr store, and reading one needs the zarr package: pip install 'auvplan[zarr]'"
    assert not (tmp_path / "field.nc").exists()
