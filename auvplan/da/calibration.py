"""How knowable a truth is to an ensemble, and how well the ensemble's spread says so.

Two diagnostics of an ensemble ``X`` ``(N, n)`` against a truth ``t`` ``(n,)`` over the same
state (every water cell of every frame):

* **span share** – the share of the ensemble mean's squared error ``e = t − x̄`` that lies in
  the span of the member anomalies ``A = X − x̄``: ``‖P_A e‖² / ‖e‖²`` with ``P_A`` the
  orthogonal projection onto the rows of ``A``. An ensemble filter corrects the mean only
  within that span (its increments are combinations of the anomalies), so the share bounds
  what any ensemble analysis can remove. An identical twin (the truth one more member)
  puts most of the error there; a real forecast system does not.
* **RMSE / spread** – the RMSE of the mean over the square root of the mean ensemble variance
  (ddof 1): ≈ 1 for a calibrated ensemble, < 1 over-dispersed, > 1 under-dispersed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Knowability:
    """The two diagnostics over the whole state and per layer.

    Attributes
    ----------
    span_share, rmse_over_spread : float
        Over every water value of the state.
    rmse, spread : float
        °C, over every water value.
    by_layer : dict
        ``{"span_share": (L,), "rmse_over_spread": (L,), "rmse": (L,), "spread": (L,)}``, NaN for a layer with no water.
    """

    span_share: float
    rmse_over_spread: float
    rmse: float
    spread: float
    by_layer: dict[str, np.ndarray]

    def attrs(self) -> dict:
        """As NetCDF attributes (``knowability_*``; per layer as arrays along the file's depth)."""
        out = {"knowability_span_share": self.span_share, "knowability_rmse_over_spread": self.rmse_over_spread}
        return out | {f"knowability_{key}_by_layer": np.asarray(values, np.float64) for key, values in self.by_layer.items()
                      if key in ("span_share", "rmse_over_spread")}


def span_share(members: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """Span share, RMSE and spread (°C) of ``members`` ``(N, n)`` against ``truth`` ``(n,)`` (finite values only).

    The projection is computed from the ``N × N`` Gram matrix of the anomalies (a least-squares
    solve, so a rank-deficient ensemble is handled), never from an ``n × n`` matrix.
    """
    members = np.asarray(members, np.float64)
    mean = members.mean(axis=0)
    anomalies, error = members - mean, np.asarray(truth, np.float64) - mean
    gram, projected = anomalies @ anomalies.T, anomalies @ error
    coefficients = np.linalg.lstsq(gram, projected, rcond=None)[0]
    squared = float(error @ error)
    share = float(projected @ coefficients) / squared if squared > 0 else float("nan")
    spread = np.sqrt(np.mean(anomalies**2) * members.shape[0] / max(members.shape[0] - 1, 1))
    return share, float(np.sqrt(squared / error.size)), float(spread)


def knowability(members: np.ndarray, truth: np.ndarray) -> Knowability:
    """:class:`Knowability` of an ensemble ``(N, T, L, H, W)`` against a truth ``(T, L, H, W)`` (land NaN).

    The state is every cell that is water (finite) in the truth and in every member at every frame.
    """
    water = np.isfinite(members).all(axis=(0, 1)) & np.isfinite(truth).all(axis=0)  # (L, H, W)
    N = members.shape[0]

    def over(cells: np.ndarray) -> tuple[float, float, float]:
        if not cells.any():
            return float("nan"), float("nan"), float("nan")
        return span_share(members[:, :, cells].reshape(N, -1), truth[:, cells].reshape(-1))

    share, rmse, spread = over(water)
    layers = np.array([over(water & (np.arange(water.shape[0]) == k)[:, None, None]) for k in range(water.shape[0])])
    with np.errstate(invalid="ignore", divide="ignore"):
        by_layer = {"span_share": layers[:, 0], "rmse_over_spread": layers[:, 1] / layers[:, 2], "rmse": layers[:, 1], "spread": layers[:, 2]}
    return Knowability(share, rmse / spread if spread > 0 else float("nan"), rmse, spread, by_layer)
