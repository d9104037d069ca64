"""The reward of Eq. 9 as a table of terms, each one function, summed in one place (:func:`combine`).

Every term reads the same :class:`Arrival` — AUVs that have just moved, as arrays that
broadcast over environments, AUVs and, for a planner's look-ahead, candidate actions — and
the scenario's ``rewards:`` block (:class:`auvplan.env.scenario.Rewards`). :data:`TERMS` lists
them; :func:`weights` reads their weights from the block; :func:`combine` sums them::

    r = (1 + r_cur) · Σ_sampling w_k · r_k + Σ_other w_k · r_k        (Eq. 9)

The sampling terms (``r_grad``, Eq. 10; ``r_info``, the ensemble's value of information, see
:mod:`auvplan.env.info`) are weighted by the scenario's ``sampling:`` mix; ``r_cur`` (Eq. 12)
is the factor on them, or 1 with ``current_factor: false``; cooperation and the penalties
(Eq. 11, 13, 14) have weight 1. Adding a term: a function of ``(arrival, cfg)`` and one line
of :data:`TERMS` (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auvplan.env.grid import trilinear

# Eq. 10 on the RankGauss score g of the gradient magnitude:
# g < −3 → −2; −3 ≤ g < −2 → −1; −2 ≤ g < −1 → 0; −1 ≤ g < 0 → 2; 0 ≤ g < 1 → 4; 1 ≤ g < 2 → 6; 2 ≤ g < 3 → 8; g ≥ 3 → 10
GRAD_EDGES = np.array([-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0])
GRAD_VALUES = np.array([-2.0, -1.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0])


@dataclass
class Arrival:
    """AUVs that have just moved, as the reward terms see them; arrays broadcast over ``(...)``.

    Attributes
    ----------
    pos
        ``(..., 3)`` index positions (x, y, z) after the move (unchanged where it was blocked).
    frame
        The frame the AUVs arrive at (the move ran from ``frame - 1``).
    heading
        ``(...)`` headings after the move, rad counter-clockwise from east.
    current
        East and north current at departure, km/h, ``(...)`` each; None when the scenario has no currents.
    collided, out_of_range
        ``(...)`` bool: the move was blocked by land, seabed or an obstacle / would have left the region.
    distance_km
        ``(..., n)`` distances to the ``n`` AUVs of the fleet, km.
    others
        Broadcastable to ``distance_km``: True where the entry is another AUV (None: off the diagonal).
    gradient_score
        ``(T, L, H, W)`` RankGauss score of the gradient over each step (``dtemp_rg``, NaN as 0).
    r_info
        ``(...)`` value of information of the samples in reward units (0 where not scored).
    """

    pos: np.ndarray
    frame: int
    heading: np.ndarray
    current: tuple[np.ndarray, np.ndarray] | None
    collided: np.ndarray
    out_of_range: np.ndarray
    distance_km: np.ndarray
    others: np.ndarray | None
    gradient_score: np.ndarray
    r_info: np.ndarray | float = 0.0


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


# -- the terms: each a function of (arrival, the scenario's rewards block) → (...) reward ------
def gradient(a: Arrival, cfg) -> np.ndarray:
    """``r_grad`` (Eq. 10) of the gradient over the step that ended at the arrival."""
    return r_grad(trilinear(a.gradient_score, a.frame - 1, a.pos))


def information(a: Arrival, cfg) -> np.ndarray:
    """``r_info``: scored by the sample memory (:mod:`auvplan.env.info`) before the terms are read."""
    return np.broadcast_to(a.r_info, a.heading.shape)


def current(a: Arrival, cfg) -> np.ndarray:
    """``r_cur`` (Eq. 12); 0 without currents."""
    return r_cur(a.heading, *a.current) if a.current is not None else np.zeros(a.heading.shape)


def cooperation(a: Arrival, cfg) -> np.ndarray:
    """``r_collab`` (Eq. 11)."""
    return r_collab(a.distance_km, cfg.d_min_km, cfg.k_collab, cfg.penalty, a.others)


def obstacle(a: Arrival, cfg) -> np.ndarray:
    """``r_obst`` (Eq. 13): the penalty on a blocked move."""
    return np.where(a.collided, cfg.penalty, 0.0)


def region(a: Arrival, cfg) -> np.ndarray:
    """``r_range`` (Eq. 14): the penalty on a move that would leave the region."""
    return np.where(a.out_of_range, cfg.penalty, 0.0)


@dataclass(frozen=True)
class Term:
    """One line of :data:`TERMS`.

    ``sampling`` names the term in the scenario's ``sampling:`` mix (its weight), None for a term of
    weight 1; ``factor`` marks ``r_cur``, the factor ``(1 + r_cur)`` on the sampling terms.
    """

    function: Callable[[Arrival, object], np.ndarray]
    description: str
    sampling: str | None = None
    factor: bool = False


TERMS: dict[str, Term] = {
    "r_grad": Term(gradient, "sampling reward of the temperature gradient (Eq. 10)", sampling="gradient"),
    "r_info": Term(information, "sampling reward of the ensemble's information", sampling="info"),
    "r_collab": Term(cooperation, "cooperation reward (Eq. 11)"),
    "r_cur": Term(current, "current-following reward (Eq. 12)", factor=True),
    "r_obst": Term(obstacle, "obstacle penalty (Eq. 13)"),
    "r_range": Term(region, "region penalty (Eq. 14)"),
}
FACTOR = "r_cur"  # the term of the factor (1 + r_cur) on the sampling terms


def sampling_names() -> dict[str, str]:
    """The sampling terms by their name in a scenario's ``sampling:`` mix: ``{"gradient": "r_grad", "info": "r_info", …}``."""
    return {term.sampling: name for name, term in TERMS.items() if term.sampling}


def weights(cfg, sampling: dict[str, float] | None = None) -> dict[str, float]:
    """Each summed term's weight: the ``sampling:`` mix (or ``sampling``, ``{"gradient": w, "info": w}``) for the sampling terms, 1 else."""
    mix = cfg.sampling_weights() if sampling is None else sampling
    return {name: mix.get(term.sampling, 0.0) if term.sampling else 1.0 for name, term in TERMS.items() if not term.factor}


def parts(arrival: Arrival, cfg) -> dict[str, np.ndarray]:
    """Every term of :data:`TERMS` of ``arrival`` (``(...)`` arrays, reward units)."""
    return {name: term.function(arrival, cfg) for name, term in TERMS.items()}


def combine(parts: dict[str, np.ndarray], weights: dict[str, float], current_factor: bool = True) -> np.ndarray:
    """Eq. 9 of the terms: ``(1 + r_cur) · Σ_sampling w_k r_k + Σ_other w_k r_k`` (``current_factor``: the ``1 + r_cur``)."""
    total = 0.0
    for name, term in TERMS.items():
        if term.sampling:
            total = total + weights[name] * parts[name]
    if current_factor:
        total = (1.0 + parts[FACTOR]) * total
    for name, term in TERMS.items():
        if not (term.sampling or term.factor):
            total = total + weights[name] * parts[name]
    return total
