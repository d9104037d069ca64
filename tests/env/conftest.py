"""A small hand-made field.nc for environment tests: 0.1° cells, 10 layers, every value chosen."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.contracts import FIELD_FORMAT
from auvplan.env import Scenario
from auvplan.env.info import InfoSettings, info_variables

N_TIME, N_LAYER, N_LAT, N_LON = 21, 10, 20, 30
LON0, LAT0, STEP = 112.0, 17.0, 0.1


def make_field(grad_score: float = 0.5, u: float | None = 0.0, v: float = 0.0, mask: np.ndarray | None = None) -> xr.Dataset:
    """A valid field.nc dataset with uniform RankGauss gradient ``grad_score`` and uniform currents (m/s)."""
    shape = (N_TIME, N_LAYER, N_LAT, N_LON)
    mask = np.ones(shape[1:], bool) if mask is None else mask
    water = np.broadcast_to(mask, shape)
    cube, gcube = ("time", "depth", "lat", "lon"), ("gtime", "depth", "lat", "lon")
    times = pd.Timestamp("2021-07-01") + pd.to_timedelta(np.arange(N_TIME) * 6, unit="h")
    data = {
        "temp": (cube, np.where(water, 25.0, np.nan)),
        "temp_rg": (cube, np.where(water, 0.0, np.nan)),
        "dtemp": (gcube, np.where(water[1:], 0.1, np.nan)),
        "dtemp_rg": (gcube, np.where(water[1:], grad_score, np.nan)),
        "mask": (cube[1:], mask.astype(np.int8)),
    }
    for name in ("temp_rg", "dtemp_rg"):
        data[f"{name[:-3]}_rg_quantiles"] = ("quantile", np.linspace(0, 1, 5))
        data[f"{name[:-3]}_rg_references"] = ("quantile", np.linspace(0, 1, 5))
    if u is not None:
        data["u"] = (cube, np.where(water, u, np.nan))
        data["v"] = (cube, np.where(water, v, np.nan))
    coords = {
        "time": times.values, "gtime": times.values[1:], "depth": np.arange(N_LAYER) * 10.0,
        "lat": LAT0 + STEP * np.arange(N_LAT), "lon": LON0 + STEP * np.arange(N_LON),
    }
    return xr.Dataset(data, coords=coords, attrs={"auvplan_format": FIELD_FORMAT})


def scenario(starts, **overrides) -> Scenario:
    """A scenario from plain data: ``starts`` as [lon, lat, layer]; other keys as in YAML."""
    fleet = {"starts": [list(s) for s in starts], **overrides.pop("fleet", {})}
    return Scenario.from_mapping({"fleet": fleet, **overrides}, source="test.yaml")


@pytest.fixture
def field() -> xr.Dataset:
    return make_field()


def info_field(n_members: int = 6) -> xr.Dataset:
    return with_ensemble(make_field(), n_members)


def with_ensemble(field: xr.Dataset, n_members: int = 6) -> xr.Dataset:
    """``field`` with the info tables of a random, spatially correlated ensemble around it."""
    rng = np.random.default_rng(1)
    shape = (n_members,) + field.temp.shape
    noise = rng.normal(size=shape).cumsum(axis=3)
    members = xr.DataArray(25.0 + noise, dims=("member",) + field.temp.dims, coords={d: field[d] for d in field.temp.dims})
    return field.assign(info_variables(members, field, InfoSettings()))


def varied_field(u: float | None = 0.2, seed: int = 0) -> xr.Dataset:
    """:func:`make_field` with RankGauss temperature and gradient drawn from a standard normal, as RankGauss values are."""
    field = make_field(u=u)
    rng = np.random.default_rng(seed)
    return field.assign(
        temp_rg=field.temp_rg.where(field.temp_rg.isnull(), rng.standard_normal(field.temp_rg.shape)),
        dtemp_rg=field.dtemp_rg.where(field.dtemp_rg.isnull(), rng.standard_normal(field.dtemp_rg.shape)),
    )
