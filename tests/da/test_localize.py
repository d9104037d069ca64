"""The sparse taper from grid-index windows equals the dense points × observations taper."""

import numpy as np

from auvplan.da.localize import KM_PER_DEG, Taper, gaspari_cohn, ocean_taper
from auvplan.ocean.model import OceanGrid


def dense_taper(lon, lat, depth, obs_lon, obs_lat, obs_depth, radius_km, radius_m):
    """The definition, on every (point, observation) pair: ``(n, p)``."""
    lat_mean = np.deg2rad(0.5 * (lat[:, None] + obs_lat[None, :]))
    east = (lon[:, None] - obs_lon[None, :]) * KM_PER_DEG * np.cos(lat_mean)
    north = (lat[:, None] - obs_lat[None, :]) * KM_PER_DEG
    return gaspari_cohn(np.hypot(east, north), radius_km) * gaspari_cohn(depth[:, None] - obs_depth[None, :], radius_m)


def test_the_neighbour_search_finds_every_pair_the_dense_taper_has():
    rng = np.random.default_rng(1)
    lon, lat, depth = np.linspace(110, 115, 31), np.linspace(15, 20, 29), np.array([0, 5, 10, 20, 40, 80, 150, 300.0])
    water = rng.random((depth.size, lat.size, lon.size)) > 0.2
    obs = rng.uniform(109.8, 115.2, 40), rng.uniform(14.8, 20.2, 40), rng.uniform(0, 300, 40)  # some just outside the grid
    z, y, x = np.meshgrid(depth, lat, lon, indexing="ij")
    dense = dense_taper(x[water], y[water], z[water], *obs, 80.0, 60.0)
    taper = ocean_taper(OceanGrid(lon, lat, depth, water), *obs, 80.0, 60.0, block=7)
    assert taper.weights.nnz == np.count_nonzero(dense) > 1000
    np.testing.assert_array_equal(taper.points, np.flatnonzero(dense.max(axis=1) > 0))
    np.testing.assert_array_equal(taper.weights.toarray(), dense[taper.points])


def test_padded_rows_of_a_taper():
    taper = Taper.from_dense(np.array([[0.5, 0.0, 0.2], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    np.testing.assert_array_equal(taper.points, [0, 2])
    index, weight = taper.rows(np.array([0, 1]))
    np.testing.assert_array_equal(index, [[0, 2], [1, 0]])
    np.testing.assert_array_equal(weight, [[0.5, 0.2], [1.0, 0.0]])
    assert [list(rows) for rows in taper.blocks(1)] == [[1], [0]]  # fewest observations first
    np.testing.assert_array_equal(taper.maximum(), [0.5, 1.0])
