"""The Gaspari–Cohn taper of one distance, compiled (numba): what the info reward's kernels weigh a sample's reach with.

The same function as :func:`auvplan.da.localize.gaspari_cohn` (the filters' localisation, on numpy arrays), for one
distance at a time inside compiled loops (:mod:`auvplan.env.info`, :mod:`auvplan.env.serial_info`).
"""

from __future__ import annotations

import numba


@numba.njit(nogil=True, cache=True)
def taper(distance: float, radius: float) -> float:  # pragma: no cover - compiled
    """Gaspari–Cohn at ``distance`` for a taper reaching 0 at ``radius`` (:func:`auvplan.da.localize.gaspari_cohn`)."""
    r = abs(distance) / (0.5 * radius)
    if r >= 2.0:
        return 0.0
    if r <= 1.0:
        value = (((-0.25 * r + 0.5) * r + 0.625) * r - 5.0 / 3.0) * r * r + 1.0
    else:
        value = ((((r / 12.0 - 0.5) * r + 0.625) * r + 5.0 / 3.0) * r - 5.0) * r + 4.0 - 2.0 / (3.0 * r)
    return min(max(value, 0.0), 1.0)
