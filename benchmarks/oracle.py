"""Benchmark-only planning with the full ensemble (and the truth): a serial square-root ensemble
update, and the oracle planner built on it (issue #22). Not in the package's planner table.

:class:`SerialEnsemble` (in :mod:`auvplan.planners.info_rollout`, whose ``score="serial"`` uses it on the
field's EOF tables) holds the prior ensemble mean and anomalies ``(N, T, L, H, W)`` on the
field's grid and frames and assimilates one sample at a time with the serial ensemble
square-root filter (Whitaker & Hamill 2002) on the **full** ensemble (no EOF truncation). A sample at cell
``c`` and frame ``k`` informs the water cells within ``radius_km`` horizontally and ``radius_m``
in depth at frames ``k`` and later (the filter carries increments forward, never back), localised
like the filters do (R-localisation: the error at point ``g`` is ``R / ρ_g``) with a Gaussian
taper ``ρ = exp(−½ (d_h / ℓ_h)² − ½ (d_z / ℓ_z)²)``, cut at the radii, whose length scales
``ℓ = radius / (2 √(10/3))`` match the filters' Gaspari–Cohn of those radii (Gaspari & Cohn 1999).
For each point: gain ``K_g = cov(g, c) / (σ_c² + R_g)``, mean ``μ_g += K_g d``, anomalies
``A_g −= α_g K_g A_c`` with ``α_g = 1 / (1 + √(R_g / (σ_c² + R_g)))``, so the variance drops by
exactly ``K_g cov(g, c)``.

Two scores of a candidate sample: :meth:`SerialEnsemble.variance_drop` (the expected drop of the
summed error variance, °C², prior-only) and :meth:`SerialEnsemble.error_drop` (the drop of the
mean's squared error against the truth when the sample's true value is assimilated, °C²).

:class:`OraclePlanner`: each AUV in turn takes the move whose sample (the true value at the
arrival cell) lowers the mean's squared error against the truth most, then the ensemble is
updated with that sample's true innovation before the next AUV chooses; the starts are
assimilated first. Without the truth the same planner is the prior-only serial greedy.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.env import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.planners.info_rollout import SerialEnsemble


class OraclePlanner:
    """Truth-aware sequential greedy on the serial ensemble update (the module docstring); one environment only.

    Without a ``truth`` it is the prior-only serial greedy (``name = "serial-greedy"``): each move scored by
    the expected variance drop (:meth:`SerialEnsemble.variance_drop`), the anomalies updated in turn —
    the plain sequential greedy that issue #22 asks info-greedy to match.
    """

    def __init__(self, seed: int | None = None, *, members: np.ndarray, truth: np.ndarray | None, grid: tuple, radius_km: float = 50.0,
                 radius_m: float = 100.0, obs_error: float = 0.1):
        del seed  # deterministic
        self.name = "oracle" if truth is not None else "serial-greedy"
        self._args = (members, *grid)
        self._options = {"radius_km": radius_km, "radius_m": radius_m, "obs_error": obs_error, "truth": truth}
        self.state: SerialEnsemble | None = None

    def reset(self, env: FleetEnv) -> None:
        if env.n_envs != 1:
            raise ValueError("the oracle plans one environment")
        self.state = SerialEnsemble(*self._args, **self._options)
        for cell in np.stack(env.grid.nearest_cell(env.pos[0]), axis=-1):  # the starts, AUV by AUV
            self.state.assimilate(cell, 0)

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(1, n_auv)``: each AUV's move with the largest drop of the squared error, the ensemble updated in turn."""
        chosen = np.zeros((1, env.n_auv), int)
        arrival = env.transition(env.pos[:, :, None, :], env.heading[..., None], np.arange(N_ACTIONS), env.t)["pos"][0]  # [A, 81, 3]
        for i in range(env.n_auv):
            cells = np.stack(env.grid.nearest_cell(arrival[i]), axis=-1)  # [81, 3]
            unique, back = np.unique(cells, axis=0, return_inverse=True)
            score = self.state.error_drop if self.state.error is not None else self.state.variance_drop
            drop = score(unique, env.t + 1)[back.ravel()]
            chosen[0, i] = int(drop.argmax())
            self.state.assimilate(cells[chosen[0, i]], env.t + 1)
        return chosen


def ensemble_and_truth(folder: Path, field: xr.Dataset, members: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """The first ``members`` members ``(N, T, L, H, W)`` and the truth ``(T, L, H, W)`` of an ``auvplan synth`` folder on ``field``'s frames."""
    times = field.time.values
    with xr.open_dataset(folder / "ensemble.nc") as ens, xr.open_dataset(folder / "truth.nc") as truth:
        prior = ens.temp.isel(member=slice(members)).sel(time=times).transpose("member", "time", "depth", "lat", "lon").values
        true = truth.temp.sel(time=times).transpose("time", "depth", "lat", "lon").values
    return prior, true


def oracle_factory(folder: Path, field: xr.Dataset, members: int = 32, truth: bool = True, **options):
    """A constructor ``(seed=) → OraclePlanner`` for ``auvplan.planners.BASELINES`` (registered at run time by the benchmarks):
    the oracle, or with ``truth=False`` the prior-only serial greedy."""
    prior, true = ensemble_and_truth(folder, field, members)
    grid = (field.lon.values, field.lat.values, field.depth.values)
    return functools.partial(OraclePlanner, members=prior, truth=true if truth else None, grid=grid, **options)
