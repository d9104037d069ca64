"""Localisation: the Gaspari–Cohn taper of horizontal (km) and vertical (m) distances."""

from __future__ import annotations

import numpy as np

from auvplan.geo import KM_PER_DEG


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


def ocean_taper(lon, lat, depth, obs_lon, obs_lat, obs_depth, radius_km: float, radius_m: float) -> np.ndarray:
    """``(n, p)`` taper between state points (flattened ``lon``, ``lat``, ``depth`` arrays of length ``n``)
    and ``p`` observations: Gaspari–Cohn in horizontal distance times Gaspari–Cohn in depth."""
    lat_mean = np.deg2rad(0.5 * (lat[:, None] + obs_lat[None, :]))
    east = (lon[:, None] - obs_lon[None, :]) * KM_PER_DEG * np.cos(lat_mean)
    north = (lat[:, None] - obs_lat[None, :]) * KM_PER_DEG
    return gaspari_cohn(np.hypot(east, north), radius_km) * gaspari_cohn(depth[:, None] - obs_depth[None, :], radius_m)
