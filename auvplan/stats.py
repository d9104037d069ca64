"""Summary statistics shared by reports, figures and benchmarks."""

from __future__ import annotations

import numpy as np
from scipy import stats


def mean_ci(values) -> tuple[float, float]:
    """Mean and the half-width of its 95 % confidence interval (Student t); NaN half-width for one value."""
    values = np.asarray(list(values), float)
    if values.size == 0:
        return float("nan"), float("nan")
    if values.size == 1:
        return float(values[0]), float("nan")
    half = stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / np.sqrt(values.size)
    return float(values.mean()), float(half)


def gain_percent(score: float, reference: float) -> float:
    """The RMSE gain of ``score`` over ``reference``, % (``100 · (1 − score / reference)``); NaN when the reference is 0
    (a prior that is already the truth: there is nothing to improve)."""
    return 100 * (1 - score / reference) if reference > 0 else float("nan")


def paired_gains(scores, reference) -> tuple[float, float]:
    """The RMSE gain of ``scores`` over ``reference`` against the same truths, % (``100 · (1 − score / reference)`` per
    truth): its mean and 95 % CI half-width (:func:`mean_ci`), paired by truth."""
    return mean_ci(100 * (1 - np.asarray(scores, float) / np.asarray(reference, float)))


def cycle_summary(rows) -> list[dict]:
    """Per strategy and window of the rows of an observe–assimilate loop (``cycle``, ``strategy``, ``seed``,
    ``rmse_analysis``; ``auvplan cycle``'s cycles.csv): the analysis RMSE's mean and 95 % CI half-width over the seeds, and the gain over
    random paths of the same seed (%, mean and CI of the paired differences; NaN for the references)."""
    random = {(r.cycle, r.seed): r.rmse_analysis for r in rows if r.strategy == "random"}
    out = []
    for strategy in dict.fromkeys(r.strategy for r in rows):
        for cycle in sorted({r.cycle for r in rows if r.strategy == strategy}):
            mine = [r for r in rows if r.strategy == strategy and r.cycle == cycle]
            rmse, half = mean_ci([r.rmse_analysis for r in mine])
            paired = [100 * (random[(cycle, r.seed)] - r.rmse_analysis) / random[(cycle, r.seed)] for r in mine if (cycle, r.seed) in random]
            gain, gain_half = mean_ci(paired) if strategy not in ("random", "no observations") else (float("nan"), float("nan"))
            out.append({"cycle": cycle, "strategy": strategy, "seeds": len(mine), "rmse_analysis": rmse, "rmse_ci": half,
                        "gain_over_random_percent": gain, "gain_ci": gain_half})
    return out
