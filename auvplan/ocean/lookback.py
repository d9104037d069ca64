"""Compiled kernel of the bilinear look-back on water cells (numba), for :meth:`TracerModel.advect_water`.

Kept apart so that importing :mod:`auvplan.ocean.model` does not import numba; the kernel is
compiled on first use and cached on disk. Arithmetic is float32 in the order of
:func:`auvplan.ocean.model.bilinear`, so the results are the same to the bit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(inline="always", cache=True)
def _at(values, m, s):  # pragma: no cover - compiled
    """Member ``m``'s value at water number ``s`` (0 where the cell has no water: ``s`` < 0)."""
    return values[m, s] if s >= 0 else np.float32(0.0)


@numba.njit(inline="always", cache=True)
def _current(now, later, m, k, j, i):  # pragma: no cover - compiled
    """Mean of two frames' velocity at a cell, float32, not-finite values taken as 0."""
    a, b = np.float32(now[m, k, j, i]), np.float32(later[m, k, j, i])
    a = a if np.isfinite(a) else np.float32(0.0)
    b = b if np.isfinite(b) else np.float32(0.0)
    return np.float32(0.5) * (a + b)


@numba.njit(parallel=True, nogil=True, cache=True)
def bilinear_water(values, u_now, u_later, v_now, v_later, source, layer, row, col, scale_x, scale_y):  # pragma: no cover - compiled
    """Look back along the mean of two frames' currents from each water cell and interpolate the water ``values``.

    ``values``: ``(N, n)`` float32 at the ``n`` water cells; ``u_now`` … ``v_later``: ``(N, L, H, W)`` m s-1 of the
    two frames; ``source`` ``(L, H, W)``: the water number of each cell's nearest water cell of its layer (−1: none);
    ``layer``, ``row``, ``col`` ``(n,)``: the water cells; ``scale_x`` ``(H,)`` and ``scale_y``: seconds / cell size.
    """
    N, n = values.shape
    ny, nx = source.shape[1], source.shape[2]
    one, zero = np.float32(1.0), np.float32(0.0)
    top_y, top_x = np.float32(ny - 1), np.float32(nx - 1)
    out = np.empty((N, n), np.float32)
    for m in numba.prange(N):
        for c in range(n):
            k, j, i = layer[c], row[c], col[c]
            y = min(max(np.float32(j) - _current(v_now, v_later, m, k, j, i) * scale_y, zero), top_y)
            x = min(max(np.float32(i) - _current(u_now, u_later, m, k, j, i) * scale_x[j], zero), top_x)
            j0, i0 = min(int(y), ny - 2), min(int(x), nx - 2)
            fy, fx = y - np.float32(j0), x - np.float32(i0)
            a, b = _at(values, m, source[k, j0, i0]), _at(values, m, source[k, j0, i0 + 1])
            d, e = _at(values, m, source[k, j0 + 1, i0]), _at(values, m, source[k, j0 + 1, i0 + 1])
            top = a * (one - fx) + b * fx
            bottom = d * (one - fx) + e * fx
            out[m, c] = top * (one - fy) + bottom * fy
    return out
