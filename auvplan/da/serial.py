"""The serial ensemble square-root update (Whitaker & Hamill 2002), one sample at a time: the
exact drop of the ensemble's error variance that a sample brings given the samples before it,
localised as the filters localise. ``info-greedy`` scores moves with it; the experiments' oracle and
serial greedy run it on the full ensemble (and the truth).

A sample at cell ``c`` and frame ``k`` informs the water cells within ``radius_km`` horizontally and
``radius_m`` in depth at frames ``k`` and later (the filters carry increments forward, never back),
R-localised (the error at point ``g`` is ``R / ρ_g``) with the filters' Gaspari–Cohn taper
``ρ = GC(d_h, radius_km) · GC(d_z, radius_m)`` (:func:`auvplan.da.localize.gaspari_cohn`). Per point:
``K_g = cov(g, c) / (σ_c² + R_g)``, mean ``+= K_g d``, anomalies ``−= α_g K_g A_c`` with ``α_g = 1 / (1 +
√(R_g / (σ_c² + R_g)))``: the variance drops by exactly ``K_g cov(g, c)``, so without localisation a set of
samples gets the Kalman filter's reduction (tests/env/test_info_fidelity.py).
"""

from __future__ import annotations

import copy

import numpy as np

from auvplan.da.localize import gaspari_cohn
from auvplan.geo import KM_PER_DEG


def half_box(lon: np.ndarray, lat: np.ndarray, radius_km: float) -> tuple[int, int]:
    """Rows and columns on either side of a cell that cover the taper's ``radius_km`` anywhere on the grid (the
    columns at its highest latitude, where they are narrowest), at most the axes' sizes."""
    dy = float(np.diff(lat).mean()) * KM_PER_DEG if lat.size > 1 else np.inf
    dx = (float(np.diff(lon).mean()) if lon.size > 1 else np.inf) * KM_PER_DEG * np.cos(np.deg2rad(lat)).min()
    return int(min(np.floor(radius_km / dy), lat.size)), int(min(np.floor(radius_km / dx), lon.size))


class SerialEnsemble:
    """The ensemble mean ``(T, L, H, W)`` and anomalies ``(N, T, L, H, W)`` (÷ √(N − 1), float32), updated one sample at a time.

    Parameters
    ----------
    members
        ``(N, T, L, H, W)`` prior members, °C (NaN on land).
    lon, lat, depth
        The grid's axes (degrees, degrees, m).
    radius_km, radius_m
        Localisation radii (the filter's ``--localization-km`` / ``--localization-m``; the taper is 0 beyond).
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

    @classmethod
    def from_tables(cls, tables, lon, lat, depth, water: np.ndarray) -> SerialEnsemble:
        """Prior-only, on a field's EOF anomalies: ``tables`` has ``anomaly`` ``(T, L, H, W, K)`` (already ÷ √(N − 1), °C),
        ``radius_km``, ``radius_m`` and ``R`` (°C²) — an :class:`auvplan.env.info.InfoTables`; ``water`` is ``(L, H, W)``."""
        out = cls.__new__(cls)
        out.anomaly = np.ascontiguousarray(np.moveaxis(tables.anomaly, -1, 0))
        out.water, out.mean, out.error = np.asarray(water, bool), None, None
        out.lon, out.lat, out.depth = (np.asarray(a, float) for a in (lon, lat, depth))
        out.radius_km, out.radius_m, out.R = float(tables.radius_km), float(tables.radius_m), float(tables.R)
        return out

    def copy(self) -> SerialEnsemble:
        """An independent copy of the state (anomalies, mean, error); the grid is shared."""
        out = copy.copy(self)
        out.anomaly = self.anomaly.copy()
        out.mean, out.error = (None if a is None else a.copy() for a in (self.mean, self.error))
        return out

    def variance_drop(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)`` °C²: the drop of the error variance summed over the water and the frames from ``frame`` on, of one
        sample at each cell ``(C, 3)`` (z, y, x) alone, given the samples assimilated so far (repeated cells computed once)."""
        unique, back = np.unique(np.asarray(cells, np.intp).reshape(-1, 3), axis=0, return_inverse=True)
        _, _, _, _, cov, gain, _ = self._gains(unique, frame)
        return np.einsum("cfs,cfs->c", gain, cov)[back.ravel()]

    def error_drop(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)`` °C²: the drop of the mean's squared error against the truth, summed over the water and the frames from
        ``frame`` on, when the true value at each cell ``(C, 3)`` is assimilated alone (repeated cells computed once)."""
        unique, back = np.unique(np.asarray(cells, np.intp).reshape(-1, 3), axis=0, return_inverse=True)
        box, *_, gain, _ = self._gains(unique, frame)
        error = self.error[(slice(frame, None),) + box].reshape(1, gain.shape[1], -1)
        step = gain * self.innovation(unique, frame)[:, None, None]
        return -np.einsum("cfs,cfs->c", step, 2.0 * error + step)[back.ravel()]

    def innovation(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """``(C,)``: truth − mean at the cells (the true innovation without observation noise), °C."""
        cells = np.asarray(cells, np.intp)
        return -self.error[frame, cells[:, 0], cells[:, 1], cells[:, 2]]

    def assimilate(self, cell, frame: int, innovation: float | None = None) -> float:
        """Update the mean (and the error) and the anomalies with one sample at ``cell`` (z, y, x) and ``frame``; return the
        drop of the summed variance it brought (°C², :meth:`variance_drop` before the update).

        ``innovation`` (value − mean at the cell, °C) defaults to the true one; without a truth only the
        anomalies change (the variance does not depend on the value).
        """
        cells = np.asarray(cell, np.intp).reshape(1, 3)
        box, local, point, var, cov, gain, rho = self._gains(cells, frame)
        d = self.innovation(cells, frame)[0] if innovation is None and self.error is not None else innovation
        r_local = self.R / np.maximum(rho, 1e-300)  # where ρ = 0 the gain is 0 and nothing changes
        alpha = 1.0 / (1.0 + np.sqrt(r_local / (var[0] + r_local)))
        target = (slice(None), slice(frame, None)) + box
        shape = self.anomaly[target].shape
        self.anomaly[target] = (local - (alpha * gain)[0][None] * point[0][:, None, None]).reshape(shape)
        if d is not None and self.mean is not None:
            step = (gain[0] * d).reshape(shape[1:])
            self.mean[(slice(frame, None),) + box] += step
            if self.error is not None:
                self.error[(slice(frame, None),) + box] += step
        return float(np.einsum("fs,fs->", gain[0], cov[0]))

    def _box(self, cells: np.ndarray) -> tuple[slice, slice, slice]:
        """Layers, rows and columns covering the localisation support of every cell ``(C, 3)`` (z, y, x)."""
        near = np.abs(self.depth[:, None] - self.depth[cells[:, 0]][None, :]) <= self.radius_m
        layers = np.flatnonzero(near.any(axis=1))
        hy, hx = half_box(self.lon, self.lat, self.radius_km)
        y0, y1 = max(cells[:, 1].min() - hy, 0), min(cells[:, 1].max() + hy + 1, self.lat.size)
        x0, x1 = max(cells[:, 2].min() - hx, 0), min(cells[:, 2].max() + hx + 1, self.lon.size)
        return slice(layers[0], layers[-1] + 1), slice(y0, y1), slice(x0, x1)

    def _taper(self, cells: np.ndarray, box) -> np.ndarray:
        """``(C, nz, ny, nx)``: the filters' taper between each cell and the box's water cells (0 beyond the radii)."""
        z, y, x = (np.arange(s.start, s.stop) for s in box)
        lat_c, lon_c, dep_c = self.lat[cells[:, 1]], self.lon[cells[:, 2]], self.depth[cells[:, 0]]
        north = (self.lat[y][None, :] - lat_c[:, None]) * KM_PER_DEG  # [C, ny]
        coslat = np.cos(np.deg2rad(0.5 * (self.lat[y][None, :] + lat_c[:, None])))
        east = (self.lon[x][None, None, :] - lon_c[:, None, None]) * KM_PER_DEG * coslat[:, :, None]  # [C, ny, nx]
        horizontal = gaspari_cohn(np.hypot(east, north[:, :, None]), self.radius_km)
        vertical = gaspari_cohn(self.depth[z][None, :] - dep_c[:, None], self.radius_m)  # [C, nz]
        return horizontal[:, None] * vertical[:, :, None, None] * self.water[box][None]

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
