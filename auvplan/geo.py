"""Geodesy: the spherical Earth every module uses (positions in degrees, distances in km) and the longitude conventions."""

from __future__ import annotations

import math

import numpy as np

EARTH_RADIUS_M = 6_371_000.0  # mean Earth radius, m
KM_PER_DEG = math.radians(1.0) * EARTH_RADIUS_M / 1000.0  # km per degree of latitude (≈ 111.195)


def wrap_longitude(lon, reference) -> np.ndarray:
    """Longitudes ``lon`` (degrees) shifted by whole turns into the 360° centred on the ``reference``
    longitudes (a grid), so that positions and grids given in −180…180 and 0–360 compare
    consistently; NaN stays NaN."""
    ref, lon = np.asarray(reference, float), np.asarray(lon, float)
    start = 0.5 * (np.nanmin(ref) + np.nanmax(ref)) - 180.0
    inside = (lon >= start) & (lon < start + 360.0)  # left exactly as they are: no rounding from the shift
    return np.where(inside | np.isnan(lon), lon, start + np.mod(lon - start, 360.0))
