"""Names, dimensions, units and format versions of the files passed between steps.

``validate_*`` functions list exactly what is missing or wrong, so a later step can reject a
file with one clear message instead of failing deep inside.
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from auvplan.errors import InputError

FIELD_FORMAT = "field/1"
FIELD_VARIABLES = {
    "temp": ("time", "depth", "lat", "lon"),
    "temp_rg": ("time", "depth", "lat", "lon"),
    "dtemp": ("gtime", "depth", "lat", "lon"),
    "dtemp_rg": ("gtime", "depth", "lat", "lon"),
    "mask": ("depth", "lat", "lon"),
    "temp_rg_quantiles": ("quantile",),
    "temp_rg_references": ("quantile",),
    "dtemp_rg_quantiles": ("quantile",),
    "dtemp_rg_references": ("quantile",),
}
FIELD_CURRENTS = {"u": ("time", "depth", "lat", "lon"), "v": ("time", "depth", "lat", "lon")}

SYNTH_FILES = ("forecast.nc", "currents.nc", "truth.nc", "ensemble.nc")


def field_problems(ds: xr.Dataset) -> list[str]:
    """Everything that keeps ``ds`` from being a valid field.nc (empty list if valid)."""
    problems = []
    if ds.attrs.get("auvplan_format") != FIELD_FORMAT:
        problems.append(f"attribute auvplan_format is {ds.attrs.get('auvplan_format')!r}, expected {FIELD_FORMAT!r}")
    expected = dict(FIELD_VARIABLES)
    if "u" in ds or "v" in ds:
        expected.update(FIELD_CURRENTS)
    for name, dims in expected.items():
        if name not in ds:
            problems.append(f"variable '{name}' is missing")
        elif tuple(ds[name].dims) != dims:
            problems.append(f"variable '{name}' has dims {tuple(ds[name].dims)}, expected {dims}")
    for coord in ("lon", "lat", "depth"):
        if coord in ds.coords and not bool((ds[coord].diff(coord) > 0).all()):
            problems.append(f"coordinate '{coord}' is not ascending")
    if {"time", "gtime"} <= set(ds.sizes) and ds.sizes["gtime"] != ds.sizes["time"] - 1:
        problems.append(f"gtime has {ds.sizes['gtime']} frames, expected time - 1 = {ds.sizes['time'] - 1}")
    return problems


def validate_field(ds: xr.Dataset, path: str | Path) -> xr.Dataset:
    """Return ``ds`` if it is a valid field.nc, else raise one :class:`InputError` listing the problems."""
    problems = field_problems(ds)
    if problems:
        raise InputError(f"{path}: not a valid field.nc ({'; '.join(problems)})")
    return ds
