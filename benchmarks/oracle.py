"""Benchmark-only planning with the full ensemble (and the truth): a serial square-root ensemble
update, and the oracle planner built on it (issue #22). Not in the package's planner table.

:class:`SerialEnsemble` holds the prior ensemble mean and anomalies ``(N, T, L, H, W)`` on the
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
from auvplan.geo import KM_PER_DEG

GC_TO_GAUSSIAN = 2.0 * np.sqrt(10.0 / 3.0)  # Gaspari–Cohn of support radius r ≈ Gaussian of length scale r / this


class SerialEnsemble:
    """The ensemble mean ``(T, L, H, W)`` and anomalies ``(N, T, L, H, W)`` (÷ √(N − 1), float32), updated one sample at a time.

    Parameters
    ----------
    members
        ``(N, T, L, H, W)`` prior members, °C (NaN on land).
    lon, lat, depth
        The grid's axes (degrees, degrees, m).
    radius_km, radius_m
        Localisation radii (the filter's ``--localization-km`` / ``--localization-m``).
    obs_error
        Observation error standard deviation, °C.
    truth
        ``(T, L, H, W)`` nature run, °C, for :meth:`error_drop` and true innovations; None: prior-only.
    """

    def __init__(self, members: np.ndarray, lon, lat, depth, radius_km: float = 50.0, radius_m: float = 100.0, obs_error: float = 0.1,
                 truth: np.ndarray | None = None):
        members = np.asarray(members, np.float64)
        self.water = np.isfinite(members).all(axis=(0, 1))  # (L, H, W)
        members = np.nan_to_num(members, nan=0.0)
        self.mean = members.mean(axis=0)
        self.anomaly = ((members - self.mean) / np.sqrt(members.shape[0] - 1)).astype(np.float32)
        self.error = None if truth is None else np.where(self.water, self.mean - np.nan_to_num(np.asarray(truth, np.float64)), 0.0)
        self.lon, self.lat, self.depth = (np.asarray(a, float) for a in (lon, lat, depth))
        self.radius_km, self.radius_m, self.R = float(radius_km), float(radius_m), float(obs_error) ** 2

    def _box(self, cells: np.ndarray) -> tuple[slice, slice, slice]:
        """Layers, rows and columns covering the localisation support of every cell ``(C, 3)`` (z, y, x)."""
        dy = float(np.diff(self.lat).mean()) * KM_PER_DEG if self.lat.size > 1 else np.inf
        dx = (float(np.diff(self.lon).mean()) if self.lon.size > 1 else np.inf) * KM_PER_DEG * np.cos(np.deg2rad(self.lat)).min()
        near = np.abs(self.depth[:, None] - self.depth[cells[:, 0]][None, :]) <= self.radius_m
        layers = np.flatnonzero(near.any(axis=1))
        hy, hx = (int(min(np.floor(self.radius_km / d), n)) for d, n in ((dy, self.lat.size), (dx, self.lon.size)))
        y0, y1 = max(cells[:, 1].min() - hy, 0), min(cells[:, 1].max() + hy + 1, self.lat.size)
        x0, x1 = max(cells[:, 2].min() - hx, 0), min(cells[:, 2].max() + hx + 1, self.lon.size)
        return slice(layers[0], layers[-1] + 1), slice(y0, y1), slice(x0, x1)

    def _taper(self, cells: np.ndarray, box) -> np.ndarray:
        """``(C, nz, ny, nx)``: the Gaussian taper between each cell and the box's water cells (0 beyond the radii)."""
        z, y, x = (np.arange(s.start, s.stop) for s in box)
        lat_c, lon_c, dep_c = self.lat[cells[:, 1]], self.lon[cells[:, 2]], self.depth[cells[:, 0]]
        north = (self.lat[y][None, :] - lat_c[:, None]) * KM_PER_DEG  # [C, ny]
        coslat = np.cos(np.deg2rad(0.5 * (self.lat[y][None, :] + lat_c[:, None])))
        east = (self.lon[x][None, None, :] - lon_c[:, None, None]) * KM_PER_DEG * coslat[:, :, None]  # [C, ny, nx]
        horizontal = np.hypot(east, north[:, :, None])
        vertical = self.depth[z][None, :] - dep_c[:, None]  # [C, nz]
        lh, lz = self.radius_km / GC_TO_GAUSSIAN, self.radius_m / GC_TO_GAUSSIAN
        rho = np.exp(-0.5 * (horizontal / lh) ** 2)[:, None] * np.exp(-0.5 * (vertical / lz) ** 2)[:, :, None, None]
        inside = (horizontal <= self.radius_km)[:, None] & (np.abs(vertical) <= self.radius_m)[:, :, None, None]
        return np.where(inside & self.water[box][None], rho, 0.0)

    def _gains(self, cells: np.ndarray, frame: int):
        """Per cell ``(C, 3)`` at ``frame``: the box, its anomalies ``(N, F, S)``, the point anomalies ``(C, N)``, their
        variance ``(C,)``, the covariances ``(C, F, S)`` and the R-localised gains ``(C, F, S)`` (F frames from ``frame`` on)."""
        box = self._box(cells)
        local = self.anomaly[(slice(None), slice(frame, None)) + box]
        local = local.reshape(local.shape[:2] + (-1,)).astype(np.float64)
        point = self.anomaly[:, frame, cells[:, 0], cells[:, 1], cells[:, 2]].T.astype(np.float64)  # [C, N]
        var = np.einsum("cn,cn->c", point, point)
        cov = np.einsum("cn,nfs->cfs", point, local)
        rho = self._taper(cells, box).reshape(cells.shape[0], 1, -1)
        gain = rho * cov / (rho * var[:, None, None] + self.R)  # = cov / (σ² + R / ρ), 0 where ρ = 0
        return box, local, point, var, cov, gain, rho

    def variance_drop(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)`` °C²: the drop of the error variance summed over the water and the frames from ``frame`` on, of one
        sample at each cell ``(C, 3)`` (z, y, x) alone, given the samples assimilated so far."""
        _, _, _, _, cov, gain, _ = self._gains(np.asarray(cells, np.intp), frame)
        return np.einsum("cfs,cfs->c", gain, cov)

    def innovation(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)``: truth − mean at the cells (the true innovation without observation noise), °C."""
        cells = np.asarray(cells, np.intp)
        return -self.error[frame, cells[:, 0], cells[:, 1], cells[:, 2]]

    def error_drop(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)`` °C²: the drop of the mean's squared error against the truth, summed over the water and the frames from
        ``frame`` on, when the true value at each cell ``(C, 3)`` is assimilated alone."""
        cells = np.asarray(cells, np.intp)
        box, *_, gain, _ = self._gains(cells, frame)
        error = self.error[(slice(frame, None),) + box].reshape(1, gain.shape[1], -1)
        step = gain * self.innovation(cells, frame)[:, None, None]
        return -np.einsum("cfs,cfs->c", step, 2.0 * error + step)

    def assimilate(self, cell, frame: int, innovation: float | None = None) -> None:
        """Update the mean (and the error) and the anomalies with one sample at ``cell`` (z, y, x) and ``frame``.

        ``innovation`` (value − mean at the cell, °C) defaults to the true one; without a truth only the
        anomalies change (the variance does not depend on the value).
        """
        cells = np.asarray(cell, np.intp).reshape(1, 3)
        box, local, point, var, _, gain, rho = self._gains(cells, frame)
        d = self.innovation(cells, frame)[0] if innovation is None and self.error is not None else innovation
        r_local = self.R / np.maximum(rho, 1e-300)  # where ρ = 0 the gain is 0 and nothing changes
        alpha = 1.0 / (1.0 + np.sqrt(r_local / (var[0] + r_local)))
        target = (slice(None), slice(frame, None)) + box
        shape = self.anomaly[target].shape
        self.anomaly[target] = (local - (alpha * gain)[0][None] * point[0][:, None, None]).reshape(shape)
        if d is not None:
            step = (gain[0] * d).reshape(shape[1:])
            self.mean[(slice(frame, None),) + box] += step
            if self.error is not None:
                self.error[(slice(frame, None),) + box] += step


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
