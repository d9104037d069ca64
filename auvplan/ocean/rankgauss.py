"""RankGauss: a rank-based (quantile) transform to a standard normal, invertible from two tables.

Modelled on scikit-learn's ``QuantileTransformer(output_distribution="normal")``: ``fit`` learns
the empirical quantiles at evenly spaced references in [0, 1]; ``transform`` maps a value to
its interpolated rank (averaging the forward and the reversed interpolation so that ties get
their mean rank), clips it to [1e-7, 1 − 1e-7] and applies the inverse normal CDF. NaN passes
through untouched. The tables are plain arrays, stored in field.nc as ``*_rg_quantiles`` and
``*_rg_references``, so no pickles are needed to invert.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

CLIP = 1e-7


@dataclass
class RankGauss:
    """Quantile transform to N(0, 1).

    Attributes
    ----------
    n_quantiles
        Number of reference points (at most the number of finite values fitted).
    quantiles_, references_
        Learned tables, both ``(n_quantiles,)``; ``references_`` ascend from 0 to 1.
    """

    n_quantiles: int = 1000
    quantiles_: np.ndarray | None = None
    references_: np.ndarray | None = None

    def fit(self, values: np.ndarray) -> RankGauss:
        """Learn the quantiles of the finite entries of ``values`` (any shape); NaN is ignored."""
        finite = np.asarray(values, dtype=np.float64)
        finite = finite[np.isfinite(finite)]
        if finite.size == 0:
            raise ValueError("RankGauss.fit: no finite values")
        n = max(2, min(self.n_quantiles, finite.size))
        self.references_ = np.linspace(0.0, 1.0, n)
        self.quantiles_ = np.maximum.accumulate(np.quantile(finite, self.references_))
        return self

    @classmethod
    def from_tables(cls, quantiles: np.ndarray, references: np.ndarray) -> RankGauss:
        """Rebuild a fitted transform from stored tables."""
        quantiles, references = np.asarray(quantiles, float), np.asarray(references, float)
        return cls(n_quantiles=quantiles.size, quantiles_=quantiles, references_=references)

    def _tables(self) -> tuple[np.ndarray, np.ndarray]:
        if self.quantiles_ is None or self.references_ is None:
            raise ValueError("RankGauss is not fitted")
        return self.quantiles_, self.references_

    def transform(self, values: np.ndarray) -> np.ndarray:
        """Map values to N(0, 1) scores; same shape, NaN kept."""
        quantiles, references = self._tables()
        x = np.asarray(values, dtype=np.float64)
        ranks = np.interp(x, quantiles, references)
        if np.any(np.diff(quantiles) == 0):  # tied quantiles: average with the reversed interpolation
            ranks = 0.5 * (ranks - np.interp(-x, -quantiles[::-1], -references[::-1]))
        ranks = np.clip(ranks, CLIP, 1.0 - CLIP)
        return np.where(np.isnan(x), np.nan, ndtri(ranks))

    def inverse_transform(self, scores: np.ndarray) -> np.ndarray:
        """Map N(0, 1) scores back to values; NaN kept."""
        quantiles, references = self._tables()
        z = np.asarray(scores, dtype=np.float64)
        ranks = np.clip(ndtr(z), CLIP, 1.0 - CLIP)
        return np.where(np.isnan(z), np.nan, np.interp(ranks, references, quantiles))

    def fit_transform(self, values: np.ndarray) -> np.ndarray:
        """``fit`` then ``transform``."""
        return self.fit(values).transform(values)
