"""Obstacles in grid-index space: land and seabed (the field's mask), static spheres and cuboids,
dynamic cuboids in uniform linear motion, and the region's bounds.

A move is a straight segment. Spheres and cuboids are tested against it exactly (closest
point of the segment; slab intersection, in the moving box's frame for dynamic ones), so a
thin obstacle between start and end is never jumped. Land and seabed are tested at sub-steps
no more than a quarter cell apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvplan.env.grid import FieldGrid
from auvplan.env.scenario import Scenario
from auvplan.errors import ConfigError
from auvplan.geo import KM_PER_DEG

SUBSTEP_CELLS = 0.25


@dataclass(frozen=True)
class ObstacleField:
    """Everything an AUV must not enter, in index units.

    Attributes
    ----------
    water
        ``(L, H, W)`` bool: the field's water mask.
    region_lo, region_hi
        ``(3,)`` index bounds (x, y, z) of the allowed region.
    sphere_centres, sphere_radii_km, sphere_scale
        ``(S, 3)`` centres, ``(S,)`` radii, ``(S, 3)`` km per index unit near each centre.
    box_lo, box_hi
        ``(B, 3)`` static boxes.
    dynamic_lo, dynamic_hi, dynamic_velocity
        ``(D, 3)`` dynamic boxes at time 0 and their velocity in index units per hour.
    static_occupancy
        ``(L, H, W)`` bool: cell centres on land, below the seabed, in a static obstacle or
        outside the region.
    """

    water: np.ndarray
    region_lo: np.ndarray
    region_hi: np.ndarray
    sphere_centres: np.ndarray
    sphere_radii_km: np.ndarray
    sphere_scale: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray
    dynamic_lo: np.ndarray
    dynamic_hi: np.ndarray
    dynamic_velocity: np.ndarray
    static_occupancy: np.ndarray

    @classmethod
    def from_scenario(cls, scenario: Scenario, grid: FieldGrid, water: np.ndarray) -> ObstacleField:
        """Convert a scenario's obstacles and region into index space."""
        obstacles = scenario.obstacles
        region_lo, region_hi = _region_bounds(scenario, grid)
        centres = np.array([grid.to_index(*s.centre) for s in obstacles.spheres]).reshape(-1, 3)
        scale = np.stack([grid.dx_km(centres[:, 1]), np.full(len(centres), grid.dy_km), np.full(len(centres), grid.layer_km)], axis=-1)
        static = [_box(grid, c.lon, c.lat, c.layers) for c in obstacles.cuboids]
        dynamic = [_box(grid, c.lon, c.lat, c.layers) for c in obstacles.dynamic]
        velocity = np.array([
            [c.velocity_kmh[0] / (KM_PER_DEG * grid.dlon * np.cos(np.deg2rad(np.mean(c.lat)))), c.velocity_kmh[1] / grid.dy_km, 0.0]
            for c in obstacles.dynamic
        ]).reshape(-1, 3)
        field = cls(
            water=water, region_lo=region_lo, region_hi=region_hi,
            sphere_centres=centres, sphere_radii_km=np.array([s.radius_km for s in obstacles.spheres]), sphere_scale=scale,
            box_lo=np.array([b[0] for b in static]).reshape(-1, 3), box_hi=np.array([b[1] for b in static]).reshape(-1, 3),
            dynamic_lo=np.array([b[0] for b in dynamic]).reshape(-1, 3), dynamic_hi=np.array([b[1] for b in dynamic]).reshape(-1, 3),
            dynamic_velocity=velocity, static_occupancy=np.zeros_like(water),
        )
        L, H, W = water.shape
        centres_of_cells = np.stack(np.meshgrid(np.arange(W), np.arange(H), np.arange(L), indexing="ij"), axis=-1).transpose(2, 1, 0, 3)
        occupied = ~water | ~field.inside_region(centres_of_cells) | field.in_static(centres_of_cells)
        return cls(**{**field.__dict__, "static_occupancy": occupied})

    def inside_region(self, pos: np.ndarray) -> np.ndarray:
        """``[...]`` bool: position inside the allowed region."""
        return np.all((pos >= self.region_lo) & (pos <= self.region_hi), axis=-1)

    def in_static(self, pos: np.ndarray) -> np.ndarray:
        """``[...]`` bool: position inside a static sphere or cuboid."""
        inside = np.zeros(pos.shape[:-1], bool)
        for centre, radius, scale in zip(self.sphere_centres, self.sphere_radii_km, self.sphere_scale):
            inside |= np.linalg.norm((pos - centre) * scale, axis=-1) < radius
        for lo, hi in zip(self.box_lo, self.box_hi):
            inside |= np.all((pos >= lo) & (pos <= hi), axis=-1)
        return inside

    def dynamic_bounds(self, t_h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(D, 3)`` lower and upper bounds of the dynamic boxes at time ``t_h`` hours."""
        shift = self.dynamic_velocity * t_h
        return self.dynamic_lo + shift, self.dynamic_hi + shift

    def occupied(self, pos: np.ndarray, t_h: float) -> np.ndarray:
        """``[...]`` bool: the cell containing each position is blocked at time ``t_h`` (outside the grid counts)."""
        in_grid, (z, y, x) = self._cells(pos)
        blocked = ~in_grid | self.static_occupancy[z, y, x]
        if len(self.dynamic_lo):
            lo, hi = self.dynamic_bounds(t_h)
            blocked |= np.any(np.all((pos[..., None, :] >= lo) & (pos[..., None, :] <= hi), axis=-1), axis=-1)
        return blocked

    def in_dynamic_cells(self, z: np.ndarray, y: np.ndarray, x: np.ndarray, t_h: float) -> np.ndarray:
        """Bool: the cells with integer indices ``z, y, x`` (broadcastable against each other) lie
        in a dynamic box at time ``t_h``. Axis-separable, so a patch of cells costs one
        comparison per axis and box."""
        inside = np.zeros(np.broadcast_shapes(z.shape, y.shape, x.shape), bool)
        lo, hi = self.dynamic_bounds(t_h)
        for (lx, ly, lz), (hx, hy, hz) in zip(lo, hi):
            inside |= ((x >= lx) & (x <= hx)) & ((y >= ly) & (y <= hy)) & ((z >= lz) & (z <= hz))
        return inside

    def segment_blocked(self, start: np.ndarray, end: np.ndarray, t0_h: float, dt_h: float) -> np.ndarray:
        """``[...]`` bool: the straight move ``start → end`` during ``[t0_h, t0_h + dt_h]`` hits something.

        Land and seabed at sub-steps (cells outside the grid are left to the range check);
        spheres, static and moving boxes exactly; and a move that ends inside the region in a cell
        :attr:`static_occupancy` marks (a cell whose centre lies in a sphere or box, or outside the
        region, while the end point itself does not), so that an AUV never stands in a cell its
        observation and :meth:`occupied` show as blocked.
        """
        hit = self._hits_land(start, end)
        in_grid, (z, y, x) = self._cells(end)
        hit |= in_grid & self.static_occupancy[z, y, x] & self.inside_region(end)
        if len(self.sphere_centres):
            hit |= _segment_hits_spheres(start, end, self.sphere_centres, self.sphere_radii_km, self.sphere_scale)
        if len(self.box_lo):
            hit |= _segment_hits_boxes(start, end, self.box_lo, self.box_hi)
        if len(self.dynamic_lo):
            move = self.dynamic_velocity  # boxes' frame: subtract their motion from the AUV's
            rel_start = start[..., None, :] - move * t0_h
            rel_end = end[..., None, :] - move * (t0_h + dt_h)
            hit |= np.any(_segment_hits_boxes_paired(rel_start, rel_end, self.dynamic_lo, self.dynamic_hi), axis=-1)
        return hit

    def _hits_land(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Land or seabed at the sub-steps of each segment: its own number of them (at most
        :data:`SUBSTEP_CELLS` apart, at least 2), so that a move's outcome never depends on the other
        segments tested with it (the action mask tests 81 at once, a step one)."""
        length = np.linalg.norm(end - start, axis=-1)
        n_sub = np.maximum(2, np.ceil(length / SUBSTEP_CELLS)).astype(np.intp)  # per segment
        steps = np.arange(1, int(n_sub.max(initial=2)) + 1).reshape((-1,) + (1,) * length.ndim)
        fractions = np.minimum(steps, n_sub) / n_sub  # a short segment repeats its end point
        points = start[None] + fractions[..., None] * (end - start)[None]
        in_grid, (z, y, x) = self._cells(points)
        return np.any(in_grid & ~self.water[z, y, x], axis=0)

    def _cells(self, pos: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Whether the cell containing each ``[..., 3]`` position is in the grid, and its (z, y, x), clamped."""
        L, H, W = self.water.shape
        cell = np.rint(pos).astype(np.intp)
        in_grid = np.all((cell >= 0) & (cell < np.array([W, H, L])), axis=-1)
        x, y, z = (np.clip(cell[..., i], 0, n - 1) for i, n in enumerate((W, H, L)))
        return in_grid, (z, y, x)


def _region_bounds(scenario: Scenario, grid: FieldGrid) -> tuple[np.ndarray, np.ndarray]:
    """Index bounds of the scenario's region, clipped to the grid; a region that misses the grid is refused."""
    L, H, W = grid.shape
    lo, hi = np.zeros(3), np.array([W - 1, H - 1, L - 1], float)
    region = scenario.region
    given = {"lon": None if region.lon is None else grid.to_index(np.array(region.lon), 0.0, 1.0)[..., 0],
             "lat": None if region.lat is None else (np.array(region.lat) - grid.lat[0]) / grid.dlat,
             "layers": None if region.layers is None else np.array(region.layers) - 1.0}
    for axis, (key, bounds) in enumerate(given.items()):
        if bounds is None:
            continue
        if bounds[1] < lo[axis] - 0.5 or bounds[0] > hi[axis] + 0.5:  # not even the edge cell of the grid
            raise ConfigError(f"{scenario.source}: region.{key}: {list(getattr(region, key))} lies outside the field "
                              f"({_extent(grid, key)}); the AUVs could not move at all")
        lo[axis], hi[axis] = np.clip(bounds, lo[axis], hi[axis])
    return lo, hi


def _extent(grid: FieldGrid, key: str) -> str:
    """The field's extent along a region key, for messages."""
    if key == "layers":
        return f"layers 1..{grid.depth.size}"
    values = grid.lon if key == "lon" else grid.lat
    return f"{key} {values[0]:.3f}..{values[-1]:.3f}"


def _box(grid: FieldGrid, lon, lat, layers) -> tuple[np.ndarray, np.ndarray]:
    """Index bounds of a box; 1-based inclusive layers cover whole cells (±0.5)."""
    lo = grid.to_index(lon[0], lat[0], layers[0] - 0.5)
    hi = grid.to_index(lon[1], lat[1], layers[1] + 0.5)
    return lo, hi


def _segment_hits_spheres(start, end, centres, radii_km, scale) -> np.ndarray:
    """``[...]`` bool: the segment passes within a radius of any sphere (distances in km)."""
    p0 = start[..., None, :] * scale
    d = (end - start)[..., None, :] * scale
    c = centres * scale
    length2 = np.maximum(np.sum(d * d, axis=-1), 1e-12)
    s = np.clip(np.sum((c - p0) * d, axis=-1) / length2, 0.0, 1.0)
    closest = p0 + s[..., None] * d
    return np.any(np.linalg.norm(closest - c, axis=-1) < radii_km, axis=-1)


def _segment_hits_boxes(start, end, lo, hi) -> np.ndarray:
    """``[...]`` bool: the segment intersects any of the boxes ``(B, 3)``."""
    return np.any(_segment_hits_boxes_paired(start[..., None, :], end[..., None, :], lo, hi), axis=-1)


def _segment_hits_boxes_paired(start, end, lo, hi) -> np.ndarray:
    """Slab test of segments ``[..., B, 3]`` against boxes ``(B, 3)``, pair by pair."""
    d = end - start
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - start) / d, (hi - start) / d
    parallel = d == 0
    inside_slab = (start >= lo) & (start <= hi)
    t_near = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2))
    t_far = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2))
    enter, leave = np.max(t_near, axis=-1), np.min(t_far, axis=-1)
    return (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)
