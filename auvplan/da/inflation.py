"""Inflation for filters in a world with model error: the prior's spread made to match its errors.

A filter that treats its ensemble as the truth's distribution grows over-confident where the
truth lies outside the members (a fraternal truth, a real ocean): its analysis spread shrinks
below its error, and later samples are trusted too little. Two remedies, each a field of every
filter (:class:`auvplan.da.methods.Filter`), applied by the window (:func:`auvplan.da.window.run_window`):

* **RTPS** (relaxation to prior spread; Whitaker & Hamill 2012, Mon. Wea. Rev. 140:3078):
  after each analysis, the anomalies of every state value are rescaled so that the spread is
  ``(1 − α)·σ_a + α·σ_b``; values no observation reached keep their spread (σ_a = σ_b).
* **adaptive prior inflation** (innovation statistics; Desroziers et al. 2005, Li et al. 2009):
  ``E[d²] = σ_HX² + R`` for the innovations ``d = y − mean(HX)``, so the factor
  ``λ² = (Σ d² − Σ R) / Σ σ_HX²`` over the window's samples so far (at least 1, at most
  :data:`LIMIT`²) is the prior's under-dispersion. The window carries each analysis into the
  next frame's background, inflation included, so the spreads are summed on the uninflated
  scale (divided by the factor already applied) and each frame applies only the change of the
  factor (:meth:`InnovationStats.step`): the inflation never compounds from frame to frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LIMIT = 4.0  # the largest adaptive inflation factor λ (a prior whose spread is a quarter of its error is beyond repair by scaling)


def relax_to_prior_spread(background: np.ndarray, analysis: np.ndarray, alpha: float) -> np.ndarray:
    """RTPS: the ``analysis`` ``(N, n)`` with each value's anomalies rescaled to the spread ``(1 − alpha)·σ_a + alpha·σ_b``
    (``σ`` of the ``analysis`` and the ``background`` ``(N, n)``); the mean is kept. ``alpha`` 0 returns ``analysis``."""
    if alpha == 0:
        return analysis
    mean = analysis.mean(axis=0)
    anomalies = analysis - mean
    sigma_a, sigma_b = anomalies.std(axis=0), background.std(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(sigma_a > 0, 1.0 + alpha * (sigma_b - sigma_a) / sigma_a, 1.0)
    return (mean + anomalies * factor).astype(analysis.dtype, copy=False)


def inflated(members: np.ndarray, factor: float) -> np.ndarray:
    """``members`` ``(N, …)`` with their anomalies about the mean scaled by ``factor``."""
    if factor == 1.0:
        return members
    mean = members.mean(axis=0)
    return mean + factor * (members - mean)


@dataclass
class InnovationStats:
    """Running sums of one window's innovations, for the adaptive prior inflation factor :meth:`factor`."""

    squared: float = 0.0  # Σ d², °C²
    noise: float = 0.0  # Σ R, °C²
    spread: float = 0.0  # Σ var(HX) (ddof 1) on the uninflated scale, °C²
    applied: float = 1.0  # the factor the background carries already

    def add(self, hx: np.ndarray, y: np.ndarray, variances: np.ndarray) -> None:
        """Add the samples ``y`` ``(p,)`` with the members there ``hx`` ``(N, p)`` (of a background that carries the factor
        applied so far) and their error variances ``(p,)``; a sample with no water value (NaN in ``hx``) is left out."""
        usable = np.isfinite(hx).all(axis=0) & np.isfinite(y)
        hx, y, variances = hx[:, usable], y[usable], np.asarray(variances)[usable]
        self.squared += float(np.sum((y - hx.mean(axis=0)) ** 2))
        self.noise += float(np.sum(variances))
        self.spread += float(np.sum(hx.var(axis=0, ddof=1))) / self.applied**2

    def factor(self) -> float:
        """λ: the multiplicative inflation of the prior that makes its spread agree with the innovations so far (1 … :data:`LIMIT`)."""
        if self.spread <= 0:
            return 1.0
        return float(np.sqrt(np.clip((self.squared - self.noise) / self.spread, 1.0, LIMIT**2)))

    def step(self) -> float:
        """The factor to scale this frame's background by: :meth:`factor` over the one it carries already (may be < 1)."""
        total = self.factor()
        change, self.applied = total / self.applied, total
        return change
