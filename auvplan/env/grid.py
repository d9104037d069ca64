"""Grid-index geometry of a field: positions, cell sizes in km, and trilinear sampling.

A position is ``(x, y, z)`` in fractional grid indices: ``x`` along lon, ``y`` along lat, ``z``
along the layers (0-based; the paper's layer ``k`` is ``z = k − 1``). Cell centres sit on
integer indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from auvplan.geo import KM_PER_DEG, wrap_longitude


@dataclass(frozen=True)
class FieldGrid:
    """The lon/lat/depth axes of a field.

    Attributes
    ----------
    lon, lat
        Ascending, evenly spaced cell centres, degrees.
    depth
        Layer depths, m.
    layer_km
        Vertical size of one layer in the kinematics, km.
    """

    lon: np.ndarray
    lat: np.ndarray
    depth: np.ndarray
    layer_km: float

    @classmethod
    def from_field(cls, field: xr.Dataset, layer_km: float | None = None) -> FieldGrid:
        lon, lat = field.lon.values.astype(float), field.lat.values.astype(float)
        dy_km = float(np.diff(lat).mean() * KM_PER_DEG) if lat.size > 1 else 1.0
        return cls(lon=lon, lat=lat, depth=field.depth.values.astype(float), layer_km=layer_km or dy_km)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(L, H, W)``: layers, latitudes, longitudes."""
        return self.depth.size, self.lat.size, self.lon.size

    @property
    def dlon(self) -> float:
        return float(np.diff(self.lon).mean()) if self.lon.size > 1 else 1.0

    @property
    def dlat(self) -> float:
        return float(np.diff(self.lat).mean()) if self.lat.size > 1 else 1.0

    @property
    def dy_km(self) -> float:
        """North–south cell size, km."""
        return self.dlat * KM_PER_DEG

    def dx_km(self, y: np.ndarray) -> np.ndarray:
        """East–west cell size at fractional lat index ``y``, km."""
        return self.dlon * KM_PER_DEG * np.cos(np.deg2rad(self.lat[0] + self.dlat * np.asarray(y)))

    def to_index(self, lon, lat, layer) -> np.ndarray:
        """``[..., 3]`` index positions of lon/lat (degrees) and 1-based layers."""
        x = (wrap_longitude(lon, self.lon) - self.lon[0]) / self.dlon  # −180…180 or 0–360: the grid's convention
        y = (np.asarray(lat, float) - self.lat[0]) / self.dlat
        return np.stack(np.broadcast_arrays(x, y, np.asarray(layer, float) - 1.0), axis=-1)

    def to_geo(self, pos: np.ndarray) -> dict[str, np.ndarray]:
        """lon, lat (degrees), 1-based fractional layer and depth (m, interpolated) of ``[..., 3]`` positions."""
        z = pos[..., 2]
        return {
            "lon": self.lon[0] + self.dlon * pos[..., 0],
            "lat": self.lat[0] + self.dlat * pos[..., 1],
            "layer": z + 1.0,
            "depth": np.interp(z, np.arange(self.depth.size), self.depth),
        }

    def km_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """3-D distance in km between index positions ``a`` and ``b`` (``[..., 3]``)."""
        d = a - b
        east = d[..., 0] * self.dx_km(0.5 * (a[..., 1] + b[..., 1]))
        return np.sqrt(east**2 + (d[..., 1] * self.dy_km) ** 2 + (d[..., 2] * self.layer_km) ** 2)

    def nearest_cell(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integer (z, y, x) of the cell containing each position, clamped to the grid."""
        L, H, W = self.shape
        ix = np.clip(np.rint(pos[..., 0]).astype(np.intp), 0, W - 1)
        iy = np.clip(np.rint(pos[..., 1]).astype(np.intp), 0, H - 1)
        iz = np.clip(np.rint(pos[..., 2]).astype(np.intp), 0, L - 1)
        return iz, iy, ix


def trilinear(volumes: np.ndarray, frame: np.ndarray | int, pos: np.ndarray) -> np.ndarray:
    """Sample ``volumes[frame]`` (``(T, L, H, W)``, finite) trilinearly at ``[..., 3]`` positions.

    ``frame`` broadcasts against ``pos[..., 0]``; positions are clamped to the grid.
    """
    _, L, H, W = volumes.shape
    x = np.clip(pos[..., 0], 0, W - 1)
    y = np.clip(pos[..., 1], 0, H - 1)
    z = np.clip(pos[..., 2], 0, L - 1)
    x0 = np.minimum(np.floor(x).astype(np.intp), max(W - 2, 0))
    y0 = np.minimum(np.floor(y).astype(np.intp), max(H - 2, 0))
    z0 = np.minimum(np.floor(z).astype(np.intp), max(L - 2, 0))
    fx, fy, fz = x - x0, y - y0, z - z0
    x1, y1, z1 = np.minimum(x0 + 1, W - 1), np.minimum(y0 + 1, H - 1), np.minimum(z0 + 1, L - 1)
    t = np.broadcast_to(frame, x.shape)
    out = np.zeros(x.shape)
    for zi, wz in ((z0, 1 - fz), (z1, fz)):
        for yi, wy in ((y0, 1 - fy), (y1, fy)):
            for xi, wx in ((x0, 1 - fx), (x1, fx)):
                out += wz * wy * wx * volumes[t, zi, yi, xi]
    return out
