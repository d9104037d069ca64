"""The local ensemble transform Kalman filter (Hunt, Kostelich & Szunyogh 2007), R-localised.

For each state variable the observations are weighted by the taper (their error variance
divided by it). The ensemble-space matrices ``P̃a = [(N − 1)/ρ I + Ỹ R⁻¹ Ỹᵀ]⁻¹`` and
``W = [(N − 1) P̃a]^½`` are never formed: with ``U = Ỹ R^-½ = Q Σ Vᵀ`` (thin SVD, ``p`` columns),
``(a I + U Uᵀ)^s = a^s (I − Q Qᵀ) + Q (a + Σ²)^s Qᵀ``, so each variable costs ``O(N p)`` after a
batched ``N × p`` SVD — cheap when, as with AUV samples, a few observations reach each point.
Multiplicative inflation ``ρ`` enters as ``a = (N − 1) / ρ``.
"""

from __future__ import annotations

import numpy as np

from auvplan.da.localize import Taper
from auvplan.parallel import map_items


def letkf_analysis(X: np.ndarray, HX: np.ndarray, y: np.ndarray, R: np.ndarray, taper: Taper, inflation: float = 1.0,
                   client=None, block: int = 4096) -> np.ndarray:
    """Analysis ensemble ``(N, n)`` from ``X`` ``(N, n)``, ``HX`` ``(N, p)``, ``y`` ``(p,)``, ``R`` ``(p,)`` and the sparse ``taper``.

    The points observations reach are analysed in blocks of ``block`` points with as many local
    observations, each point with only its own (padded to the block's most, with weight 0), on the
    workers of a ``distributed`` ``client`` if given.
    """
    N = X.shape[0]
    x_mean, y_mean = X.mean(axis=0), HX.mean(axis=0)
    Yp, innovation = HX - y_mean, y - y_mean  # [N, p], [p]
    Xa = X.copy()
    rows = taper.blocks(block)
    points = [taper.points[r] for r in rows]
    items = [(X[:, p] - x_mean[p], x_mean[p], *taper.rows(r)) for r, p in zip(rows, points)]
    for p, analysed in zip(points, map_items(client, _letkf_block, items, Yp, innovation, R, (N - 1) / inflation)):
        Xa[:, p] = analysed
    return Xa


def _letkf_block(item, Yp: np.ndarray, innovation: np.ndarray, R: np.ndarray, a: float) -> np.ndarray:
    """Analysis ``(N, m)`` of one block of points from their perturbations, means and local observations ``(m, k)``."""
    Xp, x_mean, local, taper = item  # [N, m], [m], [m, k] observation indices, [m, k] weights
    N = Xp.shape[0]
    r_inv = taper / R[local]  # [m, k]
    Y_local = np.moveaxis(Yp[:, local], 0, 1)  # [m, N, k]
    Q, sigma, _ = np.linalg.svd(Y_local * np.sqrt(r_inv)[:, None, :], full_matrices=False)  # [m, N, k'], [m, k']
    g = np.einsum("mik,mk->mi", Y_local, r_inv * innovation[local])  # [m, N] = Ỹ R⁻¹ d
    mean_weights = _apply(Q, sigma, g, a, -1.0)  # P̃a g: [m, N]
    xp = Xp.T  # [m, N]
    perturbations = np.sqrt(N - 1) * _apply(Q, sigma, xp, a, -0.5)  # (W xp) per point: [m, N]
    return (x_mean + np.einsum("mi,mi->m", xp, mean_weights))[None, :] + perturbations.T


def _apply(Q: np.ndarray, sigma: np.ndarray, v: np.ndarray, a: float, power: float) -> np.ndarray:
    """``(a I + U Uᵀ)^power v`` per point, from the thin SVD ``U = Q Σ …`` (``Q`` ``[m, N, k]``, ``v`` ``[m, N]``)."""
    coefficients = np.einsum("mik,mi->mk", Q, v)  # Qᵀ v
    inside = np.einsum("mik,mk->mi", Q, coefficients * (a + sigma**2) ** power)
    outside = a**power * (v - np.einsum("mik,mk->mi", Q, coefficients))
    return inside + outside
