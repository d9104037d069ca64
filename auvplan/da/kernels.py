"""Compiled per-frame passes of the assimilation window (numba), each reading the ensemble once.

:func:`background_at` gathers a frame's water cells and adds the carried increment;
:func:`frame_moments` takes the analysis mean and spread, the prior mean and the next
increment. Sums run member by member, the order in which numpy reduces over axis 0, so the
values equal ``X.mean(axis=0)`` and ``X.std(axis=0, ddof=1)`` to the bit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(parallel=True, nogil=True, cache=True)
def background_at(frame, cells, increment):  # pragma: no cover - compiled
    """``frame`` ``(N, cells of the grid)`` at the water ``cells`` ``(n,)`` plus ``increment`` ``(N, n)``, float64 ``(N, n)``."""
    N, n = increment.shape
    out = np.empty((N, n))
    for m in numba.prange(N):
        for c in range(n):
            out[m, c] = np.float64(frame[m, cells[c]]) + np.float64(increment[m, c])
    return out


@numba.njit(parallel=True, nogil=True, cache=True)
def frame_moments(analysis, frame, cells):  # pragma: no cover - compiled
    """``(mean, spread, prior_mean)`` ``(n,)`` float64 of ``analysis`` ``(N, n)`` and of the prior ``frame`` ``(N, cells of
    the grid)`` at the water ``cells``, and the increment ``analysis − prior`` rounded to float32 ``(N, n)``."""
    N, n = analysis.shape
    mean, spread, prior_mean = np.zeros(n), np.zeros(n), np.zeros(n)
    increment = np.empty((N, n), np.float32)
    chunk = 4096
    for start in numba.prange((n + chunk - 1) // chunk):
        block = range(start * chunk, min((start + 1) * chunk, n))
        for m in range(N):
            for c in block:
                mean[c] += analysis[m, c]
                prior_mean[c] += np.float64(frame[m, cells[c]])
                increment[m, c] = np.float32(analysis[m, c] - np.float64(frame[m, cells[c]]))
        for c in block:
            mean[c] /= N
            prior_mean[c] /= N
        if N > 1:
            for m in range(N):
                for c in block:
                    d = analysis[m, c] - mean[c]
                    spread[c] += d * d
            for c in block:
                spread[c] = np.sqrt(spread[c] / (N - 1))
    return mean, spread, prior_mean, increment


@numba.njit(nogil=True, cache=True)
def shared_draw(cumulative, positions):  # pragma: no cover - compiled
    """Per point, the particle each of the sorted ``positions`` ``(N,)`` falls to in its ``cumulative`` weights
    ``(m, N)``: ``(m, N)`` counts of cumulative weights ≤ the position (``searchsorted(…, side="right")`` per row)."""
    m, N = cumulative.shape
    out = np.empty((m, N), np.intp)
    for i in range(m):
        count = 0
        for j in range(N):
            while count < N and cumulative[i, count] <= positions[j]:
                count += 1
            out[i, j] = count
    return out
