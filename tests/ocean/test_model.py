import numpy as np
import pytest

from auvplan.ocean.model import OceanGrid, TracerModel, monotone_cubic


def open_grid(nz=2, ny=30, nx=40, res=0.1, lat0=17.0):
    lon = 112.0 + res * np.arange(nx)
    lat = lat0 + res * np.arange(ny)
    return OceanGrid(lon=lon, lat=lat, depth=np.arange(nz) * 10.0, mask=np.ones((nz, ny, nx), bool))


def blob(grid, i0, j0, width=3.0):
    j, i = np.meshgrid(np.arange(grid.lat.size), np.arange(grid.lon.size), indexing="ij")
    return np.broadcast_to(np.exp(-((i - i0) ** 2 + (j - j0) ** 2) / (2 * width**2)), grid.mask.shape).copy()


def centroid_i(field):
    weights = field[0]
    return float((weights * np.arange(weights.shape[1])[None]).sum() / weights.sum())


def test_uniform_current_carries_a_blob_the_right_distance():
    grid = open_grid()
    model = TracerModel(grid, kappa_h=0.0)
    u = 0.5  # m/s for one day = 43.2 km
    out = model.run(blob(grid, 10, 15), np.array([0.0, 86400.0]), lambda t: (u, 0.0))
    expected_cells = u * 86400.0 / grid.dx_m.mean()
    assert centroid_i(out[-1]) - centroid_i(out[0]) == pytest.approx(expected_cells, rel=0.03)
    assert out[-1].max() > 0.9  # the blob is carried, not smeared


def test_constant_field_stays_constant_with_land_and_shear():
    grid = open_grid()
    mask = grid.mask.copy()
    mask[:, 10:15, 10:20] = False
    grid = OceanGrid(grid.lon, grid.lat, grid.depth, mask)
    rng = np.random.default_rng(0)
    u, v = rng.normal(0, 0.5, mask.shape), rng.normal(0, 0.5, mask.shape)
    out = TracerModel(grid).run(np.full(mask.shape, 7.0), np.array([0.0, 43200.0]), lambda t: (u, v))
    assert np.isnan(out[-1][~mask]).all()
    np.testing.assert_allclose(out[-1][mask], 7.0, rtol=1e-12)


def test_advection_makes_no_new_extrema():
    grid = open_grid()
    rng = np.random.default_rng(1)
    start = rng.normal(size=grid.mask.shape)
    u, v = rng.normal(0, 0.5, grid.mask.shape), rng.normal(0, 0.5, grid.mask.shape)
    out = TracerModel(grid, kappa_h=0.0).run(start, np.array([0.0, 21600.0]), lambda t: (u, v))
    assert out[-1].max() <= start.max() and out[-1].min() >= start.min()


def test_diffusion_conserves_heat_with_land():
    grid = open_grid(ny=10, nx=12)
    mask = grid.mask.copy()
    mask[:, 4:6, 3:8] = False
    model = TracerModel(OceanGrid(grid.lon, grid.lat, grid.depth, mask), kappa_h=1e5)
    start = np.where(mask, np.random.default_rng(2).normal(size=mask.shape), np.nan)
    after = model.diffuse(start, 3600.0)
    assert np.nansum(after[mask]) == pytest.approx(np.nansum(start[mask]), abs=1e-9)
    assert np.nanstd(after) < 0.5 * np.nanstd(start)  # strong and still stable: sub-stepped


def test_sources_add_heat():
    grid = open_grid(ny=5, nx=5)
    out = TracerModel(grid).run(np.zeros(grid.mask.shape), np.array([0.0, 7200.0]), lambda t: (0.0, 0.0), lambda t: 1e-4)
    np.testing.assert_allclose(out[-1], 0.72)


def test_members_are_advanced_independently():
    grid = open_grid(ny=12, nx=14)
    start = np.stack([blob(grid, 5, 6), 2 * blob(grid, 8, 6)])
    both = TracerModel(grid).run(start, np.array([0.0, 10800.0]), lambda t: (np.array([0.3, -0.3])[:, None, None, None], 0.0))
    alone = TracerModel(grid).run(start[1], np.array([0.0, 10800.0]), lambda t: (-0.3, 0.0))
    np.testing.assert_allclose(both[-1, 1], alone[-1])


def test_monotone_cubic_is_exact_at_nodes_and_on_linear_fields():
    j, i = np.meshgrid(np.arange(6.0), np.arange(8.0), indexing="ij")
    field = 0.5 * i - 0.25 * j
    np.testing.assert_allclose(monotone_cubic(field, j, i), field)
    y, x = j + 0.3, i + 0.6  # off-node; compare where the 4×4 stencil lies inside the grid
    np.testing.assert_allclose(monotone_cubic(field, y, x)[1:-2, 1:-2], (0.5 * x - 0.25 * y)[1:-2, 1:-2], atol=1e-12)


def test_bilinear_is_exact_on_linear_fields_and_matches_the_cubic_limits():
    from auvplan.ocean.model import bilinear

    j, i = np.meshgrid(np.arange(6.0), np.arange(8.0), indexing="ij")
    field = 0.5 * i - 0.25 * j
    y, x = np.clip(j + 0.3, 0, 5), np.clip(i - 0.6, 0, 7)
    np.testing.assert_allclose(bilinear(field, y, x), 0.5 * x - 0.25 * y, atol=1e-12)
    np.testing.assert_allclose(bilinear(field.astype(np.float32), y, x), 0.5 * x - 0.25 * y, atol=1e-5)
    with pytest.raises(ValueError, match="interpolation"):
        TracerModel(open_grid(), interpolation="spline")


def test_advecting_the_water_cells_equals_advecting_the_grid():
    grid = open_grid(nz=4, ny=12, nx=14)
    mask = grid.mask.copy()
    mask[:, 3:5, 4:7] = False
    mask[2] = False  # a dry layer
    model = TracerModel(OceanGrid(grid.lon, grid.lat, grid.depth, mask), interpolation="linear")
    rng = np.random.default_rng(3)
    field = np.where(mask, rng.normal(size=(2,) + mask.shape), np.nan).astype(np.float32)
    (u, u_later), (v, v_later) = ([rng.normal(0, 0.4, field.shape).astype(np.float32) for _ in range(2)] for _ in range(2))
    u[0, 0, 0, 0] = np.nan  # not finite: no current
    everything = model.advect(field, 0.5 * (np.nan_to_num(u) + u_later), 0.5 * (v + v_later), 3600.0)
    np.testing.assert_array_equal(model.advect_water(field[:, mask], (u, u_later), (v, v_later), 3600.0), everything[:, mask])
