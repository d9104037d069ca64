"""Geodesy constants: the spherical Earth every module uses (positions in degrees, distances in km)."""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6_371_000.0  # mean Earth radius, m
KM_PER_DEG = math.radians(1.0) * EARTH_RADIUS_M / 1000.0  # km per degree of latitude (≈ 111.195)
