"""The paper's rewards, Eq. 9–14, vectorised over environments and AUVs; ``r_info`` is in :mod:`auvplan.env.info`."""

from __future__ import annotations

import numpy as np

# Eq. 10 on the RankGauss score g of the gradient magnitude:
# g < −3 → −2; −3 ≤ g < −2 → −1; −2 ≤ g < −1 → 0; −1 ≤ g < 0 → 2; 0 ≤ g < 1 → 4; 1 ≤ g < 2 → 6; 2 ≤ g < 3 → 8; g ≥ 3 → 10
GRAD_EDGES = np.array([-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0])
GRAD_VALUES = np.array([-2.0, -1.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0])


def r_grad(score: np.ndarray) -> np.ndarray:
    """Eq. 10: sampling reward for the RankGauss gradient score at the arrival point."""
    return GRAD_VALUES[np.digitize(score, GRAD_EDGES, right=False)]


def r_collab(distance_km: np.ndarray, d_min_km: float, k: float, penalty: float, others: np.ndarray | None = None) -> np.ndarray:
    """Eq. 11: ``penalty`` if any other AUV is closer than ``d_min_km``, else ``(k / n) · Σ_{j≠i} d_ij``.

    ``distance_km`` ``(..., n)`` holds each AUV's distances to all ``n`` AUVs; ``others``
    (broadcastable, default: off the diagonal of a square ``(..., n, n)``) marks the entries
    that are other AUVs. Returns ``distance_km.shape[:-1]``; 0 for a single AUV.
    """
    n = distance_km.shape[-1]
    others = ~np.eye(n, dtype=bool) if others is None else others
    too_close = np.any((distance_km < d_min_km) & others, axis=-1)
    spread = (k / n) * np.sum(np.where(others, distance_km, 0.0), axis=-1)
    return np.where(too_close, penalty, spread)


def r_cur(heading: np.ndarray, u: np.ndarray, v: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Eq. 12: cosine of the angle between the heading and the current; 0 where there is no current."""
    speed = np.hypot(u, v)
    cosine = (np.cos(heading) * u + np.sin(heading) * v) / np.maximum(speed, eps)
    return np.where(speed > eps, cosine, 0.0)


def sampling(r_grad: np.ndarray, r_info: np.ndarray, weights: dict[str, float]) -> np.ndarray:
    """The sampling term of Eq. 9: the scenario's weighted mix of ``r_grad`` and ``r_info`` (reward units)."""
    return weights["gradient"] * r_grad + weights["info"] * r_info


def total(sample, collab, cur, obst, out_of_range) -> np.ndarray:
    """Eq. 9: ``r = (1 + r_cur) · r_sample + r_collab + r_obst + r_range``; the paper's ``r_sample`` is ``r_grad``."""
    return (1.0 + cur) * sample + collab + obst + out_of_range
