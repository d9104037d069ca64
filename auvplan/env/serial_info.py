"""The exact ``r_info`` (scenario ``rewards.info_score: serial``): the drop of the prior ensemble's summed error
variance that each sample brings under the serial square-root update, given every sample the environment's fleet
took before it — the score info-greedy and info-rollout plan with by default (:class:`auvplan.da.serial.SerialEnsemble`
on the field's EOF anomalies, the filters' Gaspari–Cohn taper, R-localised, frames from the sample's on), paid as the
learner's reward.

The default ``info_score: tables`` (:mod:`auvplan.env.info`) is a fast approximation of the same drop: it keeps only
each earlier sample's anomaly at its own point, so where two samples' supports overlap in part it errs (it overpays
samples 1–1.5 radii from their nearest earlier one by ~1.44×), and it ranks path sets by the lpf's variance drop with
Spearman ρ 0.77 against the serial score's 0.98 (``experiments/info_fidelity.py``). ``serial`` keeps the whole
anomaly field of every environment (``(n_envs, T, L, H, W, K)`` float32: 39 MiB an environment for the demo's
field) and updates the sample's support in one compiled pass per sample (~0.2 ms on the demo's grid): an ``info`` step of
8 environments is ~9× slower than with the tables (``benchmarks/env.py``). As the learner's reward it trained learners
level with the tables' in expectation over twin truths on 8 fresh oceans (−0.2 ± 1.0 points, docs/results.md), so the
tables stay the default.
"""

from __future__ import annotations

import numba
import numpy as np

from auvplan.da.serial import half_box
from auvplan.env.info import InfoTables
from auvplan.env.taper import taper
from auvplan.geo import KM_PER_DEG


class SerialInfo:
    """Per-environment anomalies updated by each sample in turn; the exact variance drop of each sample.

    Parameters
    ----------
    tables
        The field's ensemble tables: ``anomaly`` ``(T, L, H, W, K)`` (÷ √(N − 1), °C), the radii and ``R`` (°C²).
    lon, lat, depth
        The grid's axes (degrees, degrees, m).
    water
        ``(L, H, W)`` bool.
    n_envs
        Environments; their anomalies are allocated at the first :meth:`reset` (and dropped from pickles).
    """

    def __init__(self, tables: InfoTables, lon, lat, depth, water: np.ndarray, n_envs: int):
        self.prior, self.n_envs = tables.anomaly, int(n_envs)
        self.lon, self.lat, self.depth = (np.asarray(a, np.float64) for a in (lon, lat, depth))
        self.water = np.ascontiguousarray(water, np.bool_)
        self.radius_km, self.radius_m, self.R = float(tables.radius_km), float(tables.radius_m), float(tables.R)
        self.half_box = half_box(self.lon, self.lat, self.radius_km)  # the support's rows and columns, as SerialEnsemble's
        self.state: np.ndarray | None = None

    def reset(self) -> None:
        """Every environment's anomalies back to the prior's."""
        if self.state is None:
            self.state = np.empty((self.n_envs,) + self.prior.shape, np.float32)
        self.state[:] = self.prior

    def assimilate(self, cells: np.ndarray, frame: int) -> np.ndarray:
        """Update each environment with its samples at ``cells`` ``(n_envs, n, 3)`` (z, y, x) and ``frame``, in order;
        return each sample's drop of the summed error variance (°C², ``(n_envs, n)``), given the samples before it."""
        cells = np.ascontiguousarray(cells, np.int64).reshape(self.n_envs, -1, 3)
        return _assimilate(self.state, cells, int(frame), self.water, self.lon, self.lat, self.depth, self.radius_km, self.radius_m,
                           self.R, *self.half_box)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "state": None}


@numba.njit(nogil=True, cache=True)
def _assimilate(state, cells, frame, water, lon, lat, depth, radius_km, radius_m, R, hy, hx):  # pragma: no cover - compiled
    """:meth:`SerialInfo.assimilate`: for each environment and sample, the point's anomaly ``p``, then over the support
    (water, taper ρ > 0, frames ``≥ frame``) ``cov = p · a_g``, ``K_g = ρ cov / (ρ p·p + R)``, drop ``+= K_g cov`` and
    ``a_g −= α_g K_g p`` with ``α_g = 1 / (1 + √(R_g / (p·p + R_g)))``, ``R_g = R / ρ`` (as SerialEnsemble.assimilate)."""
    n_envs, n = cells.shape[0], cells.shape[1]
    T, L, H, W, K = state.shape[1:]
    drops = np.zeros((n_envs, n))
    p = np.empty(K)
    for e in range(n_envs):
        a = state[e]
        for s in range(n):
            z, y, x = cells[e, s, 0], cells[e, s, 1], cells[e, s, 2]
            var = 0.0
            for k in range(K):
                p[k] = a[frame, z, y, x, k]
                var += p[k] * p[k]
            drop = 0.0
            for layer in range(L):
                vertical = taper(depth[layer] - depth[z], radius_m)
                if vertical == 0.0:
                    continue
                for row in range(max(y - hy, 0), min(y + hy + 1, H)):
                    north = (lat[row] - lat[y]) * KM_PER_DEG
                    coslat = np.cos(np.deg2rad(0.5 * (lat[row] + lat[y])))
                    for col in range(max(x - hx, 0), min(x + hx + 1, W)):
                        if not water[layer, row, col]:
                            continue
                        east = (lon[col] - lon[x]) * KM_PER_DEG * coslat
                        rho = taper(np.sqrt(east * east + north * north), radius_km) * vertical
                        if rho == 0.0:
                            continue
                        r_local = R / rho
                        alpha = 1.0 / (1.0 + np.sqrt(r_local / (var + r_local)))
                        for t in range(frame, T):
                            cov = 0.0
                            for k in range(K):
                                cov += p[k] * a[t, layer, row, col, k]
                            gain = rho * cov / (rho * var + R)
                            drop += gain * cov
                            for k in range(K):
                                a[t, layer, row, col, k] -= alpha * gain * p[k]
            drops[e, s] = drop
    return drops
