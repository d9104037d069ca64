"""``auvplan synth``: write the synthetic ocean as the files a user would bring.

* ``forecast.nc`` — POM-like: variable ``t`` (no standard_name), 12-hourly, land and seabed
  stored as the −10 sentinel, no ``_FillValue``;
* ``currents.nc`` — CORAv2-like: 1/10°, daily, ``u``/``v`` with CF standard names on
  ``latitude``/``longitude``, land as ``_FillValue``;
* ``truth.nc`` and ``ensemble.nc`` — auvplan's own layouts (docs/formats.md), land NaN.

Every file records the forecast's RMSE against the truth; truth.nc also says how knowable the
truth is to the ensemble (:mod:`auvplan.da.calibration`: ``knowability_span_share``,
``knowability_rmse_over_spread`` and both per layer).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.contracts import CF_COORDINATES, CONVENTIONS, SYNTH_FILES, TWINS_FILE
from auvplan.da.calibration import knowability
from auvplan.ocean.synth import SynthConfig, SyntheticOcean, bathymetry_path, forecast_rmse, simulate
from auvplan.schema import validated

LAND_SENTINEL = -10.0
_PACKED = {"zlib": True, "complevel": 1, "dtype": "float32", "least_significant_digit": 3}
_ATTRS = {
    "temp": {"units": "degC", "long_name": "sea water potential temperature", "standard_name": "sea_water_potential_temperature"},
    "u": {"units": "m s-1", "long_name": "eastward sea water velocity", "standard_name": "eastward_sea_water_velocity"},
    "v": {"units": "m s-1", "long_name": "northward sea water velocity", "standard_name": "northward_sea_water_velocity"},
}


def _coords_cf(ds: xr.Dataset) -> xr.Dataset:
    aliases = {"latitude": "lat", "longitude": "lon"}  # currents.nc's names
    for name in ds.coords:
        if (canonical := aliases.get(name, name)) in CF_COORDINATES:
            ds[name].attrs = dict(CF_COORDINATES[canonical])
    if "member" in ds.coords:
        ds["member"].attrs = {"standard_name": "realization", "units": "1", "long_name": "ensemble member"}
    return ds


def layouts(ocean: SyntheticOcean) -> dict[str, tuple[xr.Dataset, dict]]:
    """File name → (dataset in its file layout, encoding)."""
    forecast = ocean.forecast.rename({"temp": "t"})
    forecast["t"] = forecast.t.fillna(LAND_SENTINEL).astype(np.float32)
    forecast["t"].attrs = {"units": "degC", "long_name": "potential temperature (POM-like; land and seabed = -10)"}
    flow = ocean.currents.rename({"lat": "latitude", "lon": "longitude"})
    out = {
        "forecast.nc": (forecast, {"t": {"zlib": True, "complevel": 1, "_FillValue": None}}),
        "currents.nc": (flow, {name: _PACKED | {"_FillValue": np.float32(-999.0)} for name in ("u", "v")}),
        "truth.nc": (ocean.truth, {name: _PACKED for name in ocean.truth.data_vars}),
        "ensemble.nc": (ocean.ensemble, {name: _PACKED for name in ocean.ensemble.data_vars}),
    }
    if ocean.twins is not None:
        out[TWINS_FILE] = (ocean.twins, {name: _PACKED for name in ocean.twins.data_vars})
    for name, (ds, _) in out.items():
        for var in ds.data_vars:
            if var in _ATTRS:
                ds[var].attrs = _ATTRS[var]
        _coords_cf(ds)
        ds.attrs.update(Conventions=CONVENTIONS, title=f"auvplan synthetic South China Sea: {name.removesuffix('.nc')}")
    return out


def run(
    out_dir: Path, config: SynthConfig, *, overwrite: bool = False, on_stage: Callable[[str], None] | None = None
) -> tuple[dict[Path, tuple[list[str], str]], dict[str, float]]:
    """Simulate and write the four files into ``out_dir``.

    ``on_stage(name)`` is called after each simulation stage and each file written.

    Returns
    -------
    written
        Path → (variables, shape description) of each file.
    summary
        ``forecast_rmse`` (the forecast's layer-mean RMSE against the truth, °C), ``span_share`` and
        ``rmse_over_spread`` (:func:`auvplan.da.calibration.knowability`); also in the files' attributes.
    """
    validated(config, "synth config")
    out_dir = Path(out_dir)
    targets = [out_dir / name for name in SYNTH_FILES + ((TWINS_FILE,) if config.twins else ())]
    with files.output_folder(out_dir, lock=False), files.claim(targets, overwrite=overwrite):
        return _write(targets, config, on_stage)


def _write(targets: list[Path], config: SynthConfig, on_stage) -> tuple[dict[Path, tuple[list[str], str]], dict[str, float]]:
    datasets, summary = simulated(config, on_stage)
    written = {}
    with files.transaction():  # the four files replaced together, or none (a full disk midway keeps the old set whole)
        for target in targets:
            ds = datasets[target.name]
            files.write_netcdf(ds, target)  # (in the encoding simulated gave it)
            if on_stage is not None:
                on_stage(f"wrote {target.name}")
            variables = [str(v) for v in ds.data_vars]
            written[target] = (variables, " × ".join(f"{d} {n}" for d, n in ds[variables[0]].sizes.items()))
    return written, summary


def simulated(config: SynthConfig, on_stage=None) -> tuple[dict[str, xr.Dataset], dict[str, float]]:
    """The synthetic ocean in its file layouts with provenance, each variable in the encoding of its file
    (:func:`layouts`; the work of :func:`run`, without files), and :func:`run`'s summary."""
    ocean = simulate(config, on_stage)
    rmse = forecast_rmse(ocean)
    known = knowability(ocean.ensemble.temp.values, ocean.truth.temp.values)
    attrs = files.provenance("synth", asdict(config), {"bathymetry": bathymetry_path()}) | {"forecast_rmse_degC": rmse, "nature": config.nature}
    datasets = {name: files.with_encoding(ds, encoding) for name, (ds, encoding) in layouts(ocean).items()}
    for ds in datasets.values():
        ds.attrs.update(attrs)
    datasets["truth.nc"].attrs.update(known.attrs())
    return datasets, {"forecast_rmse": rmse, "span_share": known.span_share, "rmse_over_spread": known.rmse_over_spread}
