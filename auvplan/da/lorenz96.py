"""Lorenz-96 (40 variables, F = 8, Δt = 0.05, RK4): the community's standard twin experiment.

``twin(filter, N, cycles)`` runs a truth, observes every variable every step with R = I, and
returns the time-mean analysis RMSE after a spin-up — the number DAPPER tabulates (LETKF,
N = 10: about 0.2).
"""

from __future__ import annotations

import numpy as np

from auvplan.da.localize import Taper, gaspari_cohn
from auvplan.da.methods import FILTERS

N_VARS, FORCING, DT = 40, 8.0, 0.05


def tendency(x: np.ndarray) -> np.ndarray:
    """dx/dt = (x_{i+1} − x_{i−2}) x_{i−1} − x_i + F, along the last axis."""
    return (np.roll(x, -1, -1) - np.roll(x, 2, -1)) * np.roll(x, 1, -1) - x + FORCING


def step(x: np.ndarray, dt: float = DT) -> np.ndarray:
    """One fourth-order Runge–Kutta step."""
    k1 = tendency(x)
    k2 = tendency(x + 0.5 * dt * k1)
    k3 = tendency(x + 0.5 * dt * k2)
    k4 = tendency(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def periodic_taper(radius: float) -> np.ndarray:
    """``(40, 40)`` Gaspari–Cohn taper of the periodic distance between variables."""
    i = np.arange(N_VARS)
    distance = np.abs(i[:, None] - i[None, :])
    return gaspari_cohn(np.minimum(distance, N_VARS - distance), radius)


# tuned here: LETKF localisation radius 10 (half-width 5) and inflation 1.03; the particle
# filters need regularisation (jitter of 0.4 prior spreads) and the LPF a tighter radius
SETTINGS = {"letkf": {"radius": 10.0, "inflation": 1.03}, "lpf": {"radius": 4.0, "jitter": 0.4}, "pf": {"jitter": 0.4}}


def twin(method: str, members: int, cycles: int = 5000, spinup: int = 500, seed: int = 0, **settings) -> float:
    """Time-mean analysis RMSE of the filter ``method`` of :data:`~auvplan.da.methods.FILTERS` over ``cycles`` after ``spinup``.

    ``settings`` override :data:`SETTINGS`: ``radius`` (variables, localised filters) and the filter's own
    parameters (``inflation``, ``jitter``, …); the observation error is 1.
    """
    options = {"radius": 10.0} | SETTINGS.get(method, {}) | settings
    radius = options.pop("radius")
    chosen = FILTERS[method](obs_error=1.0, **options)
    rng = np.random.default_rng(seed)
    truth = rng.normal(FORCING, 1.0, N_VARS)
    for _ in range(1000):  # onto the attractor
        truth = step(truth)
    X = truth + rng.normal(0.0, 1.0, (members, N_VARS))
    taper = Taper.from_dense(periodic_taper(radius)) if chosen.localised else None
    errors = []
    for cycle in range(spinup + cycles):
        truth, X = step(truth), step(X)
        y = truth + rng.normal(0.0, 1.0, N_VARS)
        X, _ = chosen.analyse(X, X, y, taper, rng)
        if cycle >= spinup:
            errors.append(np.sqrt(np.mean((X.mean(axis=0) - truth) ** 2)))
    return float(np.mean(errors))
