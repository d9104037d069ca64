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

from auvplan.env.grid import KM_PER_DEG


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

    def rows(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``start:stop`` padded to their most observations: indices and weights ``(stop − start, k)``
        (padding: observation 0 with weight 0)."""
        indptr = self.weights.indptr[start : stop + 1]
        counts = np.diff(indptr)
        k = int(counts.max(initial=0))
        slot = np.arange(k)
        inside = slot[None, :] < counts[:, None]
        at = np.where(inside, indptr[:-1, None] + slot[None, :], 0)
        return np.where(inside, self.weights.indices[at], 0), np.where(inside, self.weights.data[at], 0.0)


def ocean_taper(lon, lat, depth, water: np.ndarray, obs_lon, obs_lat, obs_depth, radius_km: float, radius_m: float) -> Taper:
    """Gaspari–Cohn in horizontal distance times Gaspari–Cohn in depth, between the water cells of a grid and ``p``
    observations.

    Parameters
    ----------
    lon, lat, depth
        Ascending grid axes (degrees, degrees, m).
    water
        ``(depth, lat, lon)`` bool; state variable ``i`` is the ``i``-th True cell in C order.
    obs_lon, obs_lat, obs_depth
        ``(p,)`` observation positions.
    radius_km, radius_m
        Distances at which the taper reaches zero.
    """
    number = np.full(water.shape, -1, np.intp)
    number[water] = np.arange(int(water.sum()))
    dlat = radius_km / KM_PER_DEG
    pieces = []
    for o in range(np.size(obs_lon)):
        rows = _window(lat, obs_lat[o] - dlat, obs_lat[o] + dlat)
        layers = _window(depth, obs_depth[o] - radius_m, obs_depth[o] + radius_m)
        if rows.size == 0 or layers.size == 0:
            continue
        # the east–west distance uses the cosine of the mean latitude, smallest at the window's far edge
        coldest = np.cos(np.deg2rad(0.5 * (np.abs(lat[rows]).max() + abs(obs_lat[o]))))
        dlon = radius_km / (KM_PER_DEG * max(coldest, 1e-6))
        columns = _window(lon, obs_lon[o] - dlon, obs_lon[o] + dlon)
        z, y, x = np.meshgrid(layers, rows, columns, indexing="ij")
        index = number[z, y, x].ravel()
        wet = index >= 0
        east = (lon[x.ravel()[wet]] - obs_lon[o]) * KM_PER_DEG * np.cos(np.deg2rad(0.5 * (lat[y.ravel()[wet]] + obs_lat[o])))
        north = (lat[y.ravel()[wet]] - obs_lat[o]) * KM_PER_DEG
        weight = gaspari_cohn(np.hypot(east, north), radius_km) * gaspari_cohn(depth[z.ravel()[wet]] - obs_depth[o], radius_m)
        keep = weight > 0
        pieces.append((index[wet][keep], np.full(keep.sum(), o), weight[keep]))
    if not pieces:
        return Taper(np.zeros(0, np.intp), sparse.csr_array((0, np.size(obs_lon))))
    point, obs, weight = (np.concatenate(parts) for parts in zip(*pieces))
    return Taper.from_pairs(point, obs, weight, np.size(obs_lon))


def _window(axis: np.ndarray, low: float, high: float) -> np.ndarray:
    """Indices of the ascending ``axis`` values in ``[low, high]``."""
    return np.arange(np.searchsorted(axis, low, side="left"), np.searchsorted(axis, high, side="right"))
