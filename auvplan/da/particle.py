"""Particle-filter building blocks and the global and localised particle filters.

Small pure functions, each tested alone: reweighting in log space, the effective sample size,
four resampling schemes, regularisation; then

* :func:`pf_analysis` — the bootstrap particle filter (SIR) over the whole state;
* :func:`lpf_analysis` — the localised particle filter of Penny & Miyoshi (2016): each grid
  point gets its own weights from the observations near it (their log-likelihood terms tapered
  by distance), and is resampled with one shared uniform draw, so neighbouring points pick the
  same particles where their weights agree and the analysis stays smooth. Points no
  observation reaches keep their prior exactly. We chose it over Poterjoy (2016) because it is
  a few vectorised lines (weights for all points at once, no sequential pass over the
  observations) and, unlike a global PF, does not collapse with a handful of observations in a
  30,000–80,000-variable state.

Arrays: ensembles ``X`` are ``(N, n)`` (members, state variables); ``HX`` ``(N, p)`` the
members in observation space; ``y`` ``(p,)``; ``R`` ``(p,)`` observation error variances;
``taper`` a sparse :class:`~auvplan.da.localize.Taper` of localisation weights in (0, 1].
"""

from __future__ import annotations

import numpy as np

from auvplan.choices import RESAMPLERS
from auvplan.da.kernels import shared_draw
from auvplan.da.localize import Taper
from auvplan.parallel import map_items

POINTS_PER_BLOCK = 4096  # points of the lpf analysed together (one task of a client's)


def normalise_log_weights(log_w: np.ndarray, axis: int = -1) -> np.ndarray:
    """Weights from log-weights: subtract the max before ``exp`` so nothing underflows to 0/0."""
    shifted = np.exp(log_w - np.max(log_w, axis=axis, keepdims=True))
    return shifted / shifted.sum(axis=axis, keepdims=True)


def log_likelihood(HX: np.ndarray, y: np.ndarray, R: np.ndarray, taper=None) -> np.ndarray:
    """Gaussian log-likelihood of each member, ``(N,)``; with ``taper`` ``(m, p)`` (dense or sparse), per point ``(m, N)``."""
    terms = -0.5 * (y[None, :] - HX) ** 2 / R[None, :]  # [N, p]
    return terms.sum(axis=1) if taper is None else np.asarray(taper @ terms.T)


def ess(weights: np.ndarray, axis: int = -1) -> np.ndarray:
    """Effective sample size ``1 / Σ w²`` of normalised weights."""
    return 1.0 / np.sum(weights**2, axis=axis)


def _from_positions(weights: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Indices of the particles whose cumulative weight interval holds each position in [0, 1)."""
    cumulative = np.cumsum(weights)
    cumulative[-1] = 1.0
    return np.searchsorted(cumulative, positions, side="right")


def resample(weights: np.ndarray, method: str, rng: np.random.Generator) -> np.ndarray:
    """``N`` particle indices drawn from normalised ``weights`` ``(N,)``; E[copies of i] = N·w_i.

    ``systematic`` (one uniform, evenly spaced), ``stratified`` (one uniform per stratum),
    ``residual`` (⌊N·w⌋ copies, the rest multinomial on the residuals — the residuals are
    renormalised, which filterpy's version (#290) does not do), ``multinomial``.
    """
    n = weights.size
    if method == "systematic":
        return _from_positions(weights, (rng.random() + np.arange(n)) / n)
    if method == "stratified":
        return _from_positions(weights, (rng.random(n) + np.arange(n)) / n)
    if method == "multinomial":
        return _from_positions(weights, np.sort(rng.random(n)))
    if method == "residual":
        copies = np.floor(n * weights).astype(int)
        rest = n - copies.sum()
        indices = np.repeat(np.arange(n), copies)
        if rest:
            residual = n * weights - copies
            indices = np.concatenate([indices, _from_positions(residual / residual.sum(), np.sort(rng.random(rest)))])
        return indices
    raise ValueError(f"resampling must be one of {', '.join(RESAMPLERS)}, got '{method}'")


def regularised(X: np.ndarray, chosen: np.ndarray, bandwidth: float, rng: np.random.Generator) -> np.ndarray:
    """The members ``chosen`` ``(N,)`` of ``X`` ``(N, n)`` plus Gaussian noise of covariance ``bandwidth``² × the
    sample covariance of ``X`` (the regularised PF of Musso, Oudjane & Le Gland 2001): ``X[chosen] + bandwidth ·
    Z · A / √(N − 1)`` with ``Z`` ``(N, N)`` standard normal and ``A`` the anomalies of ``X``, as one ``(N × N) ·
    (N × n)`` product. Each variable's noise has ``bandwidth`` × its prior spread, and the noise of a member lies in
    the ensemble's span: it keeps the fields' spatial structure and needs ``N²`` random numbers, not ``N · n``."""
    N = X.shape[0]
    mix = rng.standard_normal((N, N)) * (bandwidth / np.sqrt(N - 1))
    mix -= mix.mean(axis=1, keepdims=True)  # Z (I − 11ᵀ/N): the anomalies without forming them
    mix[np.arange(N), chosen] += 1.0
    return mix @ X


def pf_analysis(X, HX, y, R, rng, resampling: str = "systematic", jitter_factor: float = 0.0):
    """Bootstrap SIR over the whole state: weights from all observations, whole members resampled.

    Returns ``(Xa, ess)``; with ``jitter_factor`` > 0 the resampled members are :func:`regularised` with that
    bandwidth (noise of ``jitter_factor`` × each variable's prior spread, correlated as the prior is).
    """
    weights = normalise_log_weights(log_likelihood(HX, y, R))
    chosen = resample(weights, resampling, rng)
    if jitter_factor == 0 or X.shape[0] < 2:
        return X[chosen], float(ess(weights))
    return regularised(X, chosen, jitter_factor, rng), float(ess(weights))


def lpf_analysis(X, HX, y, R, taper: Taper, rng, jitter_factor: float = 0.0, client=None):
    """Localised PF (Penny & Miyoshi 2016); returns ``(Xa, ess)`` with ``ess`` ``(n,)`` per point.

    Only the points of ``taper`` are touched; each draws its particles by systematic resampling
    of its own weights with one uniform shared by all points. The points are analysed in blocks
    of :data:`POINTS_PER_BLOCK`, on the workers of a ``distributed`` ``client`` if given; the random numbers are
    drawn here first, so the result does not depend on where blocks run.
    """
    N, n = X.shape
    Xa, local_ess = X.copy(), np.full(n, float(N))
    reached = taper.points
    if reached.size == 0:
        return Xa, local_ess
    positions = (rng.random() + np.arange(N)) / N
    noise = rng.normal(size=(N, reached.size)) if jitter_factor > 0 else np.zeros((N, reached.size))
    block = POINTS_PER_BLOCK
    starts = range(0, reached.size, block)
    points = [reached[s : s + block] for s in starts]
    items = [(X[:, p], taper.weights[s : s + block], noise[:, s : s + block]) for s, p in zip(starts, points)]
    for p, (analysed, effective) in zip(points, map_items(client, _lpf_block, items, HX, y, R, positions, jitter_factor)):
        Xa[:, p], local_ess[p] = analysed, effective
    return Xa, local_ess


def _lpf_block(item, HX, y, R, positions, jitter_factor):
    """Local weights, shared-draw resampling and jitter of one block of points: ``(Xa (N, m), ess (m,))``."""
    X, taper, noise = item  # [N, m], sparse [m, p], [N, m]
    weights = normalise_log_weights(log_likelihood(HX, y, R, taper), axis=-1)  # [m, N]
    cumulative = np.cumsum(weights, axis=-1)
    cumulative[:, -1] = 1.0
    chosen = shared_draw(cumulative, positions)  # [m, N]: searchsorted, per point
    Xa = np.take_along_axis(X, chosen.T, axis=0)
    if jitter_factor > 0:
        Xa = Xa + noise * (jitter_factor * (X.std(axis=0, ddof=1) * taper.max(axis=1).toarray().ravel()))
    return Xa, ess(weights)
