"""Localisation: the Gaspari–Cohn taper of horizontal (km) and vertical (m) distances, stored sparse.

A :class:`Taper` holds only the (point, observation) pairs with a non-zero weight, so its
memory grows with what the observations reach, not with points × observations. On an ocean
grid the pairs come from grid-index windows (:func:`ocean_taper`): each observation's
candidate cells are the layers, rows and columns within its radii, found by binary search on
the axes, and the exact taper is evaluated on those only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from auvplan.geo import KM_PER_DEG
from auvplan.ocean.model import OceanGrid


def gaspari_cohn(distance: np.ndarray, radius: float) -> np.ndarray:
    """Gaspari & Cohn (1999) fifth-order taper: 1 at 0, 0 from ``radius`` on (half-width ``radius / 2``)."""
    r = np.abs(distance) / (0.5 * radius)
    near = r <= 1
    far = (r > 1) & (r < 2)
    out = np.zeros_like(r, dtype=float)
    rn = r[near]
    out[near] = -0.25 * rn**5 + 0.5 * rn**4 + 0.625 * rn**3 - 5 / 3 * rn**2 + 1
    rf = r[far]
    out[far] = rf**5 / 12 - 0.5 * rf**4 + 0.625 * rf**3 + 5 / 3 * rf**2 - 5 * rf + 4 - 2 / (3 * rf)
    return np.clip(out, 0.0, 1.0)


@dataclass(frozen=True)
class Taper:
    """Localisation weights of ``p`` observations on the ``points`` they reach.

    Attributes
    ----------
    points
        ``(m,)`` ascending indices of the state variables some observation reaches.
    weights
        ``(m, p)`` sparse CSR matrix of weights in (0, 1], row ``i`` for ``points[i]``.
    """

    points: np.ndarray
    weights: sparse.csr_array

    @classmethod
    def from_dense(cls, taper: np.ndarray) -> Taper:
        """From a dense ``(n, p)`` array (small problems, tests)."""
        taper = np.asarray(taper, float)
        points = np.flatnonzero(taper.max(axis=1, initial=0.0) > 0)
        return cls(points, sparse.csr_array(taper[points], shape=(points.size, taper.shape[1])))

    @classmethod
    def from_pairs(cls, point: np.ndarray, obs: np.ndarray, weight: np.ndarray, p: int) -> Taper:
        """From ``(point, observation, weight)`` triples (weights > 0, each pair at most once)."""
        points, row = np.unique(point, return_inverse=True)
        return cls(points, sparse.csr_array((weight, (row, obs)), shape=(points.size, p)))

    def maximum(self) -> np.ndarray:
        """``(m,)`` the largest weight of each reached point."""
        return self.weights.max(axis=1).toarray().ravel() if self.points.size else np.zeros(0)

    def rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The given rows padded to their most observations: indices and weights ``(len(rows), k)`` (padding:
        observation 0 with weight 0)."""
        first, counts = self.weights.indptr[rows], np.diff(self.weights.indptr)[rows]
        slot = np.arange(int(counts.max(initial=0)))
        inside = slot[None, :] < counts[:, None]
        at = np.where(inside, first[:, None] + slot[None, :], 0)
        return np.where(inside, self.weights.indices[at], 0), np.where(inside, self.weights.data[at], 0.0)

    def blocks(self, size: int) -> list[np.ndarray]:
        """Rows in blocks of ``size``, rows with as many observations together (so that padding stays small)."""
        order = np.argsort(np.diff(self.weights.indptr), kind="stable")
        return [order[s : s + size] for s in range(0, order.size, size)]


def ocean_taper(grid: OceanGrid, obs_lon, obs_lat, obs_depth, radius_km: float, radius_m: float, block: int = 256) -> Taper:
    """Gaspari–Cohn in horizontal distance times Gaspari–Cohn in depth, between the water cells of a grid and ``p``
    observations.

    Parameters
    ----------
    grid
        Ascending axes ``lon``, ``lat`` (degrees), ``depth`` (m) and the water ``mask`` ``(depth, lat, lon)`` (bool):
        state variable ``i`` is the ``i``-th water cell in C order.
    obs_lon, obs_lat, obs_depth
        ``(p,)`` observation positions.
    radius_km, radius_m
        Distances at which the taper reaches zero.
    block
        Observations whose windows are searched together (memory: ``block`` × the largest window).
    """
    lon, lat, depth, water = grid.lon, grid.lat, grid.depth, grid.mask
    number = np.full(water.shape, -1, np.intp)
    number[water] = np.arange(int(water.sum()))
    obs_lon, obs_lat, obs_depth = (np.asarray(a, float).ravel() for a in (obs_lon, obs_lat, obs_depth))
    dlat = radius_km / KM_PER_DEG
    rows = _windows(lat, obs_lat - dlat, obs_lat + dlat)
    layers = _windows(depth, obs_depth - radius_m, obs_depth + radius_m)
    # the east–west distance uses the cosine of the mean latitude, smallest at the row window's poleward edge
    edge = np.abs(lat[np.clip(np.stack([rows[0], rows[1] - 1]), 0, lat.size - 1)]).max(axis=0)
    dlon = radius_km / (KM_PER_DEG * np.maximum(np.cos(np.deg2rad(0.5 * (edge + np.abs(obs_lat)))), 1e-6))
    columns = _windows(lon, obs_lon - dlon, obs_lon + dlon)
    pieces = []
    for start in range(0, obs_lon.size, block):
        chosen = slice(start, start + block)
        z, y, x, inside = _boxes(*(tuple(w[chosen] for w in window) for window in (layers, rows, columns)))
        index = np.where(inside, number[z, y, x], -1)
        wet = index >= 0
        o, z, y, x = (np.broadcast_to(a, index.shape)[wet] for a in (np.arange(start, start + index.shape[0])[:, None, None, None], z, y, x))
        east = (lon[x] - obs_lon[o]) * KM_PER_DEG * np.cos(np.deg2rad(0.5 * (lat[y] + obs_lat[o])))
        north = (lat[y] - obs_lat[o]) * KM_PER_DEG
        weight = gaspari_cohn(np.hypot(east, north), radius_km) * gaspari_cohn(depth[z] - obs_depth[o], radius_m)
        keep = weight > 0
        pieces.append((index[wet][keep], o[keep], weight[keep]))
    if not pieces:
        return Taper(np.zeros(0, np.intp), sparse.csr_array((0, obs_lon.size)))
    point, obs, weight = (np.concatenate(parts) for parts in zip(*pieces))
    return Taper.from_pairs(point, obs, weight, obs_lon.size)


def _windows(axis: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and one-past-last index of the ascending ``axis`` values in ``[low, high]``, per window."""
    return np.searchsorted(axis, low, side="left"), np.searchsorted(axis, high, side="right")


def _boxes(layers, rows, columns):
    """Index arrays ``(b, nz, ny, nx)`` of ``b`` windows padded to the largest, clipped to the grid, and which are inside."""
    out, inside = [], True
    for axis, (first, stop) in enumerate((layers, rows, columns)):
        size = int((stop - first).max(initial=0))
        index = first[:, None] + np.arange(size)[None, :]  # [b, size]
        shape = [index.shape[0], 1, 1, 1]
        shape[axis + 1] = size
        inside = inside & (index < stop[:, None]).reshape(shape)
        out.append(np.minimum(index, max(int(stop.max(initial=1)) - 1, 0)).reshape(shape))
    return np.broadcast_arrays(*out, inside)
