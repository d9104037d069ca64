"""auvplan.env.obstacles in index space on the 30 × 20 × 10 test grid (x = lon, y = lat, z = layer − 1).

tests/env/test_fleet.py checks each obstacle type stops one AUV's move and the dynamic box's
velocity in index units; here the geometry itself: which cells are occupied, exact hit tests of
segments, the moving boxes' timing, and the same answers vectorised over environments and AUVs.
"""

import numpy as np
import pytest

from auvplan.env.grid import FieldGrid
from auvplan.env.obstacles import ObstacleField
from tests.env.conftest import N_LAT, N_LAYER, N_LON, make_field, scenario

SHAPE = (N_LAYER, N_LAT, N_LON)
START = [[112.3, 17.3, 1]]  # any start: the scenario's fleet plays no part here


def from_scenario(mask=None, **overrides) -> ObstacleField:
    field = make_field(u=None, mask=mask)
    sc = scenario(START, **overrides)
    return ObstacleField.from_scenario(sc, FieldGrid.from_field(field, sc.vertical_cell_km), field["mask"].values.astype(bool))


def in_index_units(water=None, **arrays) -> ObstacleField:
    """An obstacle field given directly in index units; no obstacle unless named."""
    water = np.ones(SHAPE, bool) if water is None else water
    none = np.zeros((0, 3))
    fields = dict(water=water, region_lo=np.zeros(3), region_hi=np.array([N_LON - 1, N_LAT - 1, N_LAYER - 1], float),
                  sphere_centres=none, sphere_radii_km=np.zeros(0), sphere_scale=none, box_lo=none, box_hi=none,
                  dynamic_lo=none, dynamic_hi=none, dynamic_velocity=none, static_occupancy=~water)
    return ObstacleField(**{**fields, **{k: np.asarray(v, float) for k, v in arrays.items()}})


def occupied_cells(obstacles: ObstacleField) -> set[tuple[int, int, int]]:
    """(x, y, z) of the statically occupied cells."""
    z, y, x = np.nonzero(obstacles.static_occupancy)
    return set(zip(x.tolist(), y.tolist(), z.tolist()))


def test_no_obstacles_occupies_nothing():
    obstacles = from_scenario()
    assert obstacles.static_occupancy.shape == SHAPE and not obstacles.static_occupancy.any()
    assert obstacles.sphere_centres.shape == obstacles.box_lo.shape == obstacles.dynamic_velocity.shape == (0, 3)
    np.testing.assert_allclose(obstacles.region_hi, [N_LON - 1, N_LAT - 1, N_LAYER - 1])


def test_a_cuboid_covers_its_whole_layers_and_the_cells_inside_its_bounds():
    obstacles = from_scenario(obstacles={"cuboids": [{"lon": [112.65, 112.85], "lat": [17.85, 18.15], "layers": [4, 6]}]})
    np.testing.assert_allclose(obstacles.box_lo[0], [6.5, 8.5, 2.5])  # layers 4–6 are z 3–5, ± half a cell
    np.testing.assert_allclose(obstacles.box_hi[0], [8.5, 11.5, 5.5])
    assert occupied_cells(obstacles) == {(x, y, z) for x in (7, 8) for y in (9, 10, 11) for z in (3, 4, 5)}


HORIZONTAL = {(4, 10, 4), (6, 10, 4), (5, 9, 4), (5, 11, 4)}  # face neighbours of the centre cell (5, 10, 4)
VERTICAL = {(5, 10, 3), (5, 10, 5)}


@pytest.mark.parametrize("radius_km, vertical_cell_km, neighbours", [(5, None, set()), (12, None, HORIZONTAL | VERTICAL), (12, 20, HORIZONTAL)])
def test_a_sphere_occupies_the_cells_within_its_radius_in_km(radius_km, vertical_cell_km, neighbours):
    """At 18° N a cell is 10.6 km east–west, 11.1 km north–south and, by default, as tall; diagonals are ≥ 15 km away."""
    obstacles = from_scenario(vertical_cell_km=vertical_cell_km, obstacles={"spheres": [{"centre": [112.5, 18.0, 5], "radius_km": radius_km}]})
    np.testing.assert_allclose(obstacles.sphere_centres[0], [5.0, 10.0, 4.0])
    assert occupied_cells(obstacles) == neighbours | {(5, 10, 4)}


def test_sphere_distances_use_each_axis_cell_size():
    """At 18° N a cell is 10.6 km east–west and 11.1 km north–south: 0.46 cells is inside east, outside north."""
    obstacles = from_scenario(obstacles={"spheres": [{"centre": [112.5, 18.0, 5], "radius_km": 5.0}]})
    centre = obstacles.sphere_centres[0]
    east, north = centre + [0.46, 0, 0], centre + [0, 0.46, 0]
    assert obstacles.in_static(np.stack([east, north])).tolist() == [True, False]
    assert 0.46 * obstacles.sphere_scale[0, 0] < 5.0 < 0.46 * obstacles.sphere_scale[0, 1]


def test_region_bounds_leave_only_the_cells_inside():
    obstacles = from_scenario(region={"lon": [112.25, 113.05], "lat": [17.45, 18.05], "layers": [2, 8]})
    np.testing.assert_allclose(obstacles.region_lo, [2.5, 4.5, 1.0])
    np.testing.assert_allclose(obstacles.region_hi, [10.5, 10.5, 7.0])
    assert occupied_cells(obstacles) == {(x, y, z) for x in range(N_LON) for y in range(N_LAT) for z in range(N_LAYER)} - {
        (x, y, z) for x in range(3, 11) for y in range(5, 11) for z in range(1, 8)}


def test_region_beyond_the_grid_is_clipped_to_it():
    obstacles = from_scenario(region={"lon": [100.0, 200.0], "layers": [1, 99]})
    np.testing.assert_allclose(obstacles.region_lo, [0, 0, 0])
    np.testing.assert_allclose(obstacles.region_hi, [N_LON - 1, N_LAT - 1, N_LAYER - 1])
    assert not obstacles.static_occupancy.any()


def test_land_and_seabed_are_occupied():
    mask = np.ones(SHAPE, bool)
    mask[:, 2:4, 5] = False  # an island column
    mask[8:] = False  # seabed under layer 8
    assert np.array_equal(from_scenario(mask=mask).static_occupancy, ~mask)


def test_occupied_looks_up_the_nearest_cell_and_blocks_outside_the_grid():
    mask = np.ones(SHAPE, bool)
    mask[4, 10, 7] = False
    obstacles = from_scenario(mask=mask)
    pos = np.array([[6.6, 10.4, 3.6], [6.4, 10.0, 4.0], [-0.6, 5, 5], [N_LON - 0.4, 5, 5], [3, 3, N_LAYER - 0.6], [0, 0, 0]])
    assert obstacles.occupied(pos, 0.0).tolist() == [True, False, True, True, False, False]


def test_inside_region_and_occupied_keep_the_envs_and_auvs_dims():
    obstacles = from_scenario(region={"lon": [112.25, 113.05]})
    pos = np.zeros((4, 3, 3))  # (n_envs, n_auv, xyz)
    pos[..., 0] = np.arange(12).reshape(4, 3)
    inside = obstacles.inside_region(pos)
    assert inside.shape == (4, 3)
    np.testing.assert_array_equal(inside.ravel(), (np.arange(12) >= 2.5) & (np.arange(12) <= 10.5))
    np.testing.assert_array_equal(obstacles.occupied(pos, 0.0), ~inside)


def test_dynamic_box_occupies_where_it_has_moved_to():
    obstacles = in_index_units(dynamic_lo=[[10, 0, 0]], dynamic_hi=[[11, 5, 9]], dynamic_velocity=[[0, 2, 0]])  # +2 cells/h north
    lo, hi = obstacles.dynamic_bounds(3.0)
    np.testing.assert_allclose(lo, [[10, 6, 0]])
    np.testing.assert_allclose(hi, [[11, 11, 9]])
    pos = np.array([10.5, 10.0, 4.0])
    assert [bool(obstacles.occupied(pos, t)) for t in (0.0, 2.0, 2.5, 5.0, 5.5)] == [False, False, True, True, False]


def test_in_dynamic_cells_broadcasts_a_patch_of_cells():
    obstacles = in_index_units(dynamic_lo=[[10, 0, 0]], dynamic_hi=[[11, 5, 9]], dynamic_velocity=[[0, 2, 0]])
    z, y, x = np.arange(N_LAYER)[:, None, None], np.arange(N_LAT)[None, :, None], np.arange(N_LON)[None, None, :]
    for t_h, rows in ((0.0, range(0, 6)), (0.5, range(1, 7)), (1.25, range(3, 8))):
        inside = obstacles.in_dynamic_cells(z, y, x, t_h)
        expected = np.zeros(SHAPE, bool)
        expected[:, list(rows), 10:12] = True
        np.testing.assert_array_equal(inside, expected, err_msg=f"t = {t_h} h")
    assert not in_index_units().in_dynamic_cells(z, y, x, 1.0).any()


def test_a_thin_cuboid_between_start_and_end_is_not_jumped():
    obstacles = from_scenario(obstacles={"cuboids": [{"lon": [112.70, 112.701], "lat": [17.9, 18.1], "layers": [1, 10]}]})
    assert not obstacles.static_occupancy.any()  # thinner than a cell: no cell centre inside
    start = np.array([[5.0, 10.0, 4.0], [5.0, 10.0, 4.0], [5.0, 13.0, 4.0], [9.0, 10.0, 4.0]])
    end = np.array([[9.0, 10.0, 4.0], [6.9, 10.0, 4.0], [9.0, 13.0, 4.0], [5.0, 10.5, 4.0]])  # across, short of it, beside it, back across
    assert obstacles.segment_blocked(start, end, 0.0, 6.0).tolist() == [True, False, False, True]


def test_a_segment_passing_a_sphere_is_blocked_only_within_its_radius():
    obstacles = in_index_units(sphere_centres=[[10, 10, 4]], sphere_radii_km=[5.0], sphere_scale=[[10.0, 10.0, 10.0]])
    start = np.array([[5.0, 10.4, 4.0], [5.0, 10.6, 4.0], [5.0, 10.0, 4.0], [12.0, 10.0, 4.0]])
    end = np.array([[15.0, 10.4, 4.0], [15.0, 10.6, 4.0], [9.4, 10.0, 4.0], [9.6, 10.0, 4.0]])
    # passes 4 km from the centre, passes 6 km, stops 6 km short, ends 4 km inside
    assert obstacles.segment_blocked(start, end, 0.0, 6.0).tolist() == [True, False, False, True]


def test_a_move_ending_in_a_cell_the_occupancy_marks_is_blocked_even_outside_the_sphere():
    """The sphere (5 km) holds the centre of its cell (5, 10, 4); 0.46 cells north of it is 5.1 km away, outside the
    sphere but in that cell: the move is refused, so no AUV stands where its observation shows an obstacle."""
    obstacles = from_scenario(obstacles={"spheres": [{"centre": [112.5, 18.0, 5], "radius_km": 5.0}]},
                              region={"lon": [112.25, 113.05]})
    centre = obstacles.sphere_centres[0]
    start = np.stack([centre + [0, 3.0, 0], centre + [0, 3.0, 0], centre + [-2.0, 3.0, 0]])
    end = np.stack([centre + [0, 0.46, 0], centre + [0, 0.6, 0], centre + [-4.0, 3.0, 0]])
    assert not obstacles.in_static(end).any()  # none of the ends lies in the sphere itself
    assert obstacles.occupied(end, 0.0).tolist() == [True, False, True]  # the first in its cell, the last outside the region
    # the last is left to the range check (out of range, not a collision as well)
    assert obstacles.segment_blocked(start, end, 0.0, 6.0).tolist() == [True, False, False]
    assert not obstacles.inside_region(end[2])


def test_land_is_found_between_the_ends_of_a_move():
    water = np.ones(SHAPE, bool)
    water[4, 10, 7] = False
    obstacles = in_index_units(water=water)
    start = np.array([[5.0, 10.0, 4.0], [5.0, 11.0, 4.0], [5.0, 10.0, 4.0], [1.0, 10.0, 4.0]])
    end = np.array([[9.0, 10.0, 4.0], [9.0, 11.0, 4.0], [5.0, 10.0, 6.0], [-3.0, 10.0, 4.0]])
    # across the land cell, a row north of it, vertical in water, out of the grid (left to the range check)
    assert obstacles.segment_blocked(start, end, 0.0, 6.0).tolist() == [True, False, False, False]


@pytest.mark.parametrize("t0_h, blocked", [(0.0, False), (3.0, True), (6.0, False)])
def test_a_moving_box_blocks_a_move_only_when_it_is_there(t0_h, blocked):
    """The box sweeps north across y = 10 during t ∈ [2.5, 5] h; the AUV crosses x ∈ [10, 11] 0.4–0.6 h into its move."""
    obstacles = in_index_units(dynamic_lo=[[10, 0, 0]], dynamic_hi=[[11, 5, 9]], dynamic_velocity=[[0, 2, 0]])
    assert bool(obstacles.segment_blocked(np.array([8.0, 10.0, 4.0]), np.array([13.0, 10.0, 4.0]), t0_h, 1.0)) is blocked


def test_a_box_coming_towards_the_auv_blocks_a_move_that_a_still_box_would_not():
    still = in_index_units(box_lo=[[10, 0, 0]], box_hi=[[11, 19, 9]])
    coming = in_index_units(dynamic_lo=[[10, 0, 0]], dynamic_hi=[[11, 19, 9]], dynamic_velocity=[[-1, 0, 0]])
    start, end = np.array([5.0, 10.0, 4.0]), np.array([9.0, 10.0, 4.0])  # 1 cell/h for 4 h; they meet at x = 7.5 after 2.5 h
    assert not still.segment_blocked(start, end, 0.0, 4.0) and coming.segment_blocked(start, end, 0.0, 4.0)
    assert not coming.segment_blocked(start, start + [1.0, 0, 0], 0.0, 1.0)  # stops before the box arrives


def test_segment_tests_are_the_same_vectorised_over_envs_and_auvs():
    water = np.ones(SHAPE, bool)
    water[4, 10, 7] = False
    obstacles = in_index_units(water=water, sphere_centres=[[15, 5, 4]], sphere_radii_km=[8.0], sphere_scale=[[10.6, 11.1, 11.1]],
                               box_lo=[[20, 12, 0]], box_hi=[[20.01, 16, 9]],
                               dynamic_lo=[[3, 14, 0]], dynamic_hi=[[4, 15, 9]], dynamic_velocity=[[1.0, 0.5, 0.0]])
    rng = np.random.default_rng(0)
    start = rng.uniform([0, 0, 0], [N_LON - 1, N_LAT - 1, N_LAYER - 1], (5, 4, 3))  # (n_envs, n_auv, xyz)
    end = np.clip(start + rng.normal(0, 3, start.shape), 0, [N_LON - 1, N_LAT - 1, N_LAYER - 1])
    together = obstacles.segment_blocked(start, end, 6.0, 6.0)
    alone = np.array([[bool(obstacles.segment_blocked(start[e, a], end[e, a], 6.0, 6.0)) for a in range(4)] for e in range(5)])
    assert together.shape == (5, 4)
    np.testing.assert_array_equal(together, alone)
    assert 0 < together.sum() < together.size  # the draw both hits and misses
    np.testing.assert_array_equal(obstacles.occupied(start, 6.0), [[bool(obstacles.occupied(p, 6.0)) for p in row] for row in start])
