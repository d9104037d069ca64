"""The value-of-information sampling reward ``r_info``: the drop in the prior ensemble's error
variance that a sample brings on top of the samples the fleet has already taken, as the serial
ensemble square-root update (:mod:`auvplan.da.serial`, localised as the filters localise) would
deliver it (see docs/environment.md, "r_info").

Ensemble anomalies are kept on the leading ``modes`` EOFs of the ensemble, ``a`` ``(T, L, H, W, K)``
float32 (``a · a`` is the ensemble variance they explain, °C²). A sample at cell ``c`` and frame ``k``
informs the cells ``g`` of the taper's support at frames ``t ≥ k`` (the filters carry increments
forward, never back), R-localised: its error at ``g`` is ``R / ρ_gc`` with ``ρ`` the filters'
Gaspari–Cohn taper (horizontal distance × depth).

* **The sample point, exactly as the serial update leaves it.** Each earlier sample ``j`` is kept with
  its anomaly ``x_j`` as the serial update had made it when ``j`` was taken; the new point's anomaly is
  ``x = a_c M_1 ⋯ M_n`` with ``M_j = I − β_j x_jᵀ x_j`` (the square-root update of ``j`` at ``c``,
  ``β_j = α_j ρ_j / (ρ_j x_j·x_j + R)``) over its (up to :data:`MAX_LOCAL`, the largest ``ρ``) earlier
  samples in the support, and ``x · x`` its posterior variance.
* **Its covariances with the support: ``a_g · y``, ``y = x M_n ⋯ M_1``** (the posterior covariance
  ``Π Πᵀ`` applied to ``a_c``), with the support's *prior* anomalies ``a_g`` — exact where every earlier
  update that reached ``c`` reached ``g`` alike. Where supports overlap only in part it errs: an earlier
  sample that reaches ``g`` but not ``c`` is ignored (the reward overpays: 1.44× for samples 1–1.5 radii from
  their nearest earlier one along info-greedy's tracks, docs/history/faithful-information-reward.md), one that reaches ``c`` but not ``g``
  is applied to ``g`` too. The reward is ``Σ_{t ≥ k} Σ_g w_g (a_g · y)² · (σ̄² + R) / (x·x + R)`` with
  ``w = ρ / (ρ σ̄² + R)`` and ``σ̄²`` the cell's frame-mean prior variance: the serial update's own drop
  ``Σ ρ cov² / (ρ σ² + R)`` for a first sample (up to ``σ̄²`` for ``σ²``) and, without localisation, the
  Kalman filter's reduction of any set of samples (tests/env/test_info_fidelity.py).
* **Fast**: ``Σ_{t ≥ k} Σ_g w_g a_g a_gᵀ`` is one ``K × K`` matrix per cell and frame, computed for a
  cell (all frames at once) the first time a sample reaches it and kept (``InfoTables.box_cache``); a
  reward is then a ``K × K`` quadratic form. ``gain`` (prep) is the reward of a first sample at every
  cell and frame, the scale of ``info_scale``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import xarray as xr

from auvplan.env.taper import taper
from auvplan.errors import InputError
from auvplan.geo import KM_PER_DEG

MAX_LOCAL = 8  # earlier samples a reward conditions on (those with the largest taper)
TAPER = "gaspari-cohn, R-localised"  # info_gain's attribute: tables made before it used a box, and are refused
REFERENCE_QUANTILE = 0.99  # r_info = 10 at this quantile of the first-sample gain over water (default scale)


@dataclass(frozen=True)
class InfoSettings:
    """How ``prep --ensemble`` builds the reward's tables.

    Attributes
    ----------
    localization_km, localization_m
        Radii at which the filters' Gaspari–Cohn taper reaches zero (km horizontally, m in depth).
    obs_error
        Observation error standard deviation R^½, °C.
    modes
        Leading ensemble EOFs kept (at most members − 1).
    """

    localization_km: float = 50.0
    localization_m: float = 100.0
    obs_error: float = 0.1
    modes: int = 16

    def problems(self) -> list[str]:
        """Values out of range, each message starting with its key (see :mod:`auvplan.schema`)."""
        found = [f"{key}: must be a positive number, got {getattr(self, key)}" for key in ("localization_km", "localization_m", "obs_error")
                 if not (np.isfinite(getattr(self, key)) and getattr(self, key) > 0)]
        return found + ([] if self.modes >= 1 else [f"modes: must be at least 1, got {self.modes}"])


def reduced_anomalies(members: np.ndarray, modes: int) -> np.ndarray:
    """``(T, L, H, W, K)`` float32 anomalies of ``members`` ``(N, T, L, H, W)`` (land NaN → 0) on
    their ``K = min(modes, N − 1)`` leading EOFs, scaled so that ``a · a`` is the ensemble variance
    they explain (°C²) and ``a_i · a_j`` the ensemble covariance of two points (any frames)."""
    n = members.shape[0]
    X = np.nan_to_num(members.reshape(n, -1).astype(np.float64), nan=0.0)
    X = (X - X.mean(axis=0)) / np.sqrt(n - 1)
    values, vectors = np.linalg.eigh(X @ X.T)  # N × N: the ensemble-space Gram
    k = min(int(modes), n - 1)
    top = np.argsort(values)[::-1][:k]
    coefficients = vectors[:, top]  # [N, K]: X^T coefficients are the EOFs times their singular values
    return np.ascontiguousarray((X.T @ coefficients).astype(np.float32).reshape(members.shape[1:] + (k,)))


def first_sample_gain(anomaly: np.ndarray, lon, lat, depth, settings: InfoSettings) -> np.ndarray:
    """``(T, L, H, W)`` °C²: the serial update's drop of the error variance, summed over the frames from ``k`` on and the
    taper's support, of one sample at each cell and frame ``k`` (module docstring: the reward of a first sample)."""
    return _first_gains(anomaly, *_geometry(anomaly, lon, lat, depth, settings.localization_km, settings.localization_m,
                                            settings.obs_error**2))


def _geometry(anomaly, lon, lat, depth, radius_km, radius_m, R) -> tuple:
    """What the compiled kernels need to find and weigh a cell's support: the axes (degrees, degrees, m), the radii,
    ``R`` (°C²) and each cell's frame-mean prior variance ``σ̄²`` ``(L, H, W)`` (°C²)."""
    a = anomaly.astype(np.float64)
    mean_variance = np.einsum("tlhwk,tlhwk->lhw", a, a) / anomaly.shape[0]
    return (*(np.asarray(x, np.float64) for x in (lon, lat, depth)), float(radius_km), float(radius_m), float(R), mean_variance)


@dataclass
class InfoTables:
    """What the environment needs: ``anomaly`` ``(T, L, H, W, K)``, ``gain`` ``(T, L, H, W)`` (°C², a first sample's
    reward), the taper's radii and the observation error variance ``R`` (°C²); and, filled cell by cell as samples
    reach them, each cell's weighted box covariances ``C`` (module docstring; kept out of pickles)."""

    anomaly: np.ndarray
    gain: np.ndarray
    radius_km: float
    radius_m: float
    R: float

    @classmethod
    def from_field(cls, field) -> InfoTables:
        attrs = field["info_gain"].attrs
        anomaly = np.ascontiguousarray(field["info_anomaly"].values, dtype=np.float32)
        gain = np.nan_to_num(field["info_gain"].values.astype(np.float64))
        return cls(anomaly, gain, float(attrs["localization_km"]), float(attrs["localization_m"]), float(attrs["obs_error"]) ** 2)

    def reference(self, water: np.ndarray) -> float:
        """The gain at :data:`REFERENCE_QUANTILE` over the water cells of all frames (°C²)."""
        values = self.gain[:, water]
        return float(np.quantile(values, REFERENCE_QUANTILE)) if values.size else 1.0

    def box_cache(self, grid) -> tuple[np.ndarray, np.ndarray, tuple]:
        """``C`` ``(L, H, W, T, K(K+1)/2)`` float32 (packed upper triangles; the OS commits a cell's pages when it is
        filled), the cells filled ``(L, H, W)`` and the kernels' geometry — made on first use."""
        if getattr(self, "_cache", None) is None:
            T, L, H, W, K = self.anomaly.shape
            geometry = _geometry(self.anomaly, grid.lon, grid.lat, grid.depth, self.radius_km, self.radius_m, self.R)
            self._cache = (np.zeros((L, H, W, T, K * (K + 1) // 2), np.float32), np.zeros((L, H, W), np.bool_), geometry)
        return self._cache

    def __getstate__(self) -> dict:
        return {key: value for key, value in self.__dict__.items() if key != "_cache"}


class SampleMemory:
    """The samples each environment's fleet has taken this episode, and the reward of a new one.

    A sample's place is ``(east km at the equator, north km, depth m, cos lat)`` of its cell, the first three in units
    of the taper's radii; east–west distances are measured at the new sample's latitude. Each sample is kept with its
    anomaly as the serial update had made it when the sample was taken (``post``, ``(n_envs, capacity, K)``).
    """

    def __init__(self, tables: InfoTables, grid, n_envs: int, capacity: int):
        self.tables, self.grid = tables, grid
        self.where = np.zeros((n_envs, capacity, 4), np.float32)
        self.post = np.zeros((n_envs, capacity, tables.anomaly.shape[-1]), np.float32)
        self.count = 0

    def clear(self) -> None:
        self.count = 0

    def locate(self, pos: np.ndarray, frame) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Places ``(..., 4)``, anomalies ``(..., K)`` and table index of index positions ``pos`` at ``frame``."""
        iz, iy, ix = self.grid.nearest_cell(pos)
        t, coslat = self.tables, np.cos(np.deg2rad(self.grid.lat[iy]))
        km = (ix * self.grid.dlon * KM_PER_DEG / t.radius_km, iy * self.grid.dy_km / t.radius_km, self.grid.depth[iz] / max(t.radius_m, 1e-9))
        where = np.stack([*km, coslat], axis=-1).astype(np.float32)
        index = (np.broadcast_to(frame, iz.shape), iz, iy, ix)
        return where, self.tables.anomaly[index], index

    def add(self, where: np.ndarray, anomaly: np.ndarray) -> None:
        """Append one sample per environment (``(n_envs, 4)``, ``(n_envs, K)``), or ``n`` each (``(n_envs, n, ·)``, in order:
        each conditioned on the memory and the ones before it)."""
        self._append(where, anomaly)

    def record(self, where: np.ndarray, anomaly: np.ndarray, index: tuple) -> np.ndarray:
        """:meth:`add` ``n`` samples per environment (``(n_envs, n, ·)``) and return their ``r_info`` (°C², ``(n_envs, n)``),
        sample i conditioned on the memory and samples 0..i−1: the same as scoring and adding them one after another."""
        return self._box_reward(*self._append(where, anomaly), index)

    def conditioned(self, where: np.ndarray, anomaly: np.ndarray, seen: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The serial update's anomalies at new points ``(n_envs, B, ·)`` given the earlier samples (``x``), and ``y = x Πᵀ``
        (the posterior covariances' direction, module docstring): two ``(n_envs, B, K)`` float64 arrays.

        ``seen`` ``(B,)``: how many of the memory's samples each point is conditioned on (the first ones; default all).
        """
        seen = np.full(where.shape[1], self.count, np.int64) if seen is None else np.minimum(seen, self.count).astype(np.int64)
        return _condition(where, anomaly, self.where, self.post, seen, np.full(where.shape[1], -1, np.int64), self.tables.R, MAX_LOCAL)

    def reward(self, where: np.ndarray, anomaly: np.ndarray, index: tuple, seen: np.ndarray | None = None) -> np.ndarray:
        """``r_info`` (°C²) of new samples ``(n_envs, B, ·)`` given the memory (or its first ``seen`` ``(B,)`` samples):
        ``y C yᵀ (σ̄² + R) / (x·x + R)``."""
        return self._box_reward(*self.conditioned(where, anomaly, seen), index)

    def _append(self, where: np.ndarray, anomaly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Write the samples' places and, in one compiled pass (each seeing the ones before it), their ``x``; return ``x, y``."""
        where, anomaly = (v.reshape(self.where.shape[0], -1, v.shape[-1]) for v in (where, anomaly))
        rows = self.count + np.arange(where.shape[1])
        self.where[:, rows] = where
        out = _condition(where, anomaly, self.where, self.post, rows, rows, self.tables.R, MAX_LOCAL)
        self.count += where.shape[1]
        return out

    def _box_reward(self, x: np.ndarray, y: np.ndarray, index: tuple) -> np.ndarray:
        cache, filled, geometry = self.tables.box_cache(self.grid)
        frame, iz, iy, ix = (np.broadcast_to(i, x.shape[:2]).astype(np.int64) for i in index)
        return _box_reward(x, y, frame, iz, iy, ix, self.tables.anomaly, cache, filled, *geometry)


@numba.njit(nogil=True, cache=True)
def _most_tapered(p, past, seen, chosen, weight):  # pragma: no cover - compiled
    """How many (up to ``chosen.size``) of the first ``seen`` places ``past`` ``(M, 4)`` the taper at place ``p`` reaches;
    their rows in ``chosen`` and tapers in ``weight``, sorted by taper (ties: the earlier sample first)."""
    n, size = 0, chosen.size
    for j in range(seen):
        q = past[j]
        east, north, down = (p[0] - q[0]) * p[3], p[1] - q[1], p[2] - q[2]
        if abs(down) >= 1.0 or abs(north) >= 1.0 or abs(east) >= 1.0:  # outside the support: no taper to compute
            continue
        rho = taper(np.hypot(east, north), 1.0) * taper(down, 1.0)
        if rho <= 0.0 or (n == size and rho <= weight[n - 1]):
            continue
        i = min(n, size - 1)  # insert, keeping the list sorted by taper (a full list drops its weakest)
        while i > 0 and weight[i - 1] < rho:
            weight[i], chosen[i] = weight[i - 1], chosen[i - 1]
            i -= 1
        weight[i], chosen[i] = rho, j
        n = min(n + 1, size)
    return n


@numba.njit(nogil=True, cache=True)
def _condition(where, anomaly, past_where, past_post, seen, store, R, max_local):  # pragma: no cover - compiled
    """``x``, ``y`` ``(E, B, K)`` float64: each new point's anomaly ``anomaly`` ``(E, B, K)`` after the serial updates of its
    (up to ``max_local``, the largest taper) earlier samples in time order (``x = a Π``), and ``x Πᵀ`` (the same updates
    applied backwards). Point ``b`` at ``where`` ``(E, B, 4)`` sees the first ``seen[b]`` samples of ``past_where``
    ``(E, M, 4)``, ``past_post`` ``(E, M, K)`` (their ``x`` when taken); where ``store[b] ≥ 0``, point ``b``'s ``x`` is written
    to row ``store[b]`` of ``past_post`` before the next point is conditioned. The taper is Gaspari–Cohn in the horizontal
    distance times Gaspari–Cohn in depth (radii 1 in these units), R-localised: sample ``j`` has error ``R / ρ``."""
    E, B, K = anomaly.shape
    x, y = np.empty((E, B, K)), np.empty((E, B, K))
    chosen, weight, beta = np.empty(max_local, np.int64), np.empty(max_local), np.empty(max_local)
    for e in range(E):
        for b in range(B):
            n = _most_tapered(where[e, b], past_where[e], seen[b], chosen, weight)
            order = np.argsort(chosen[:n])  # the updates in the order the samples were taken
            for k in range(K):
                x[e, b, k] = anomaly[e, b, k]
            for i in order:
                u = past_post[e, chosen[i]]
                v, c = 0.0, 0.0
                for k in range(K):
                    v += np.float64(u[k]) * u[k]
                    c += x[e, b, k] * u[k]
                r = R / weight[i]
                beta[i] = 1.0 / (1.0 + np.sqrt(r / (v + r))) / (v + r)  # α / (σ_j² + R / ρ): the square-root update
                for k in range(K):
                    x[e, b, k] -= beta[i] * c * u[k]
            for k in range(K):
                y[e, b, k] = x[e, b, k]
            if store[b] >= 0:
                for k in range(K):
                    past_post[e, store[b], k] = x[e, b, k]
            for i in order[::-1]:
                u = past_post[e, chosen[i]]
                c = 0.0
                for k in range(K):
                    c += y[e, b, k] * u[k]
                for k in range(K):
                    y[e, b, k] -= beta[i] * c * u[k]
    return x, y


@numba.njit(nogil=True, cache=True)
def _fill_cell(z, yc, xc, anomaly, out, lon, lat, depth, radius_km, radius_m, R, mean_variance):  # pragma: no cover - compiled
    """``out`` ``(T, K(K+1)/2)`` ← for each frame ``k``: ``Σ_{t ≥ k} Σ_g w_g a_{tg} a_{tg}ᵀ`` (packed upper triangle) over the
    water ``g`` of cell ``(z, yc, xc)``'s support, ``w = ρ / (ρ σ̄² + R)`` with ``ρ`` the filters' taper and ``σ̄²`` the
    cell's frame-mean prior variance."""
    T, L, H, W, K = anomaly.shape
    sbar = mean_variance[z, yc, xc]
    support, weights = np.empty((L * H * W, 3), np.int64), np.empty(L * H * W)
    n = 0
    for gz in range(L):
        vertical = taper(depth[gz] - depth[z], radius_m)
        if vertical <= 0.0:
            continue
        for gy in range(H):
            north = (lat[gy] - lat[yc]) * KM_PER_DEG
            if abs(north) >= radius_km:
                continue
            coslat = np.cos(np.deg2rad(0.5 * (lat[gy] + lat[yc])))
            for gx in range(W):
                rho = vertical * taper(np.hypot((lon[gx] - lon[xc]) * KM_PER_DEG * coslat, north), radius_km)
                if rho > 0.0 and mean_variance[gz, gy, gx] > 0.0:
                    support[n, 0], support[n, 1], support[n, 2], weights[n] = gz, gy, gx, rho / (rho * sbar + R)
                    n += 1
    a, wa, acc = np.empty((n, K)), np.empty((n, K)), np.zeros((K, K))
    for t in range(T - 1, -1, -1):
        for s in range(n):
            for i in range(K):
                a[s, i] = anomaly[t, support[s, 0], support[s, 1], support[s, 2], i]
                wa[s, i] = weights[s] * a[s, i]
        acc += np.dot(wa.T, a)  # one frame's Σ_g w_g a_g a_gᵀ as a matrix product (BLAS): ~10× the scalar loop
        m = 0
        for i in range(K):
            for j in range(i, K):
                out[t, m] = acc[i, j]
                m += 1


@numba.njit(nogil=True, cache=True)
def _quadratic(packed, y, K):  # pragma: no cover - compiled
    """``y C yᵀ`` of a packed upper-triangular ``C``."""
    total, m = 0.0, 0
    for i in range(K):
        total += packed[m] * y[i] * y[i]
        m += 1
        for j in range(i + 1, K):
            total += 2.0 * packed[m] * y[i] * y[j]
            m += 1
    return total


@numba.njit(nogil=True, cache=True)
def _scaled(q, v, mean_variance, R):  # pragma: no cover - compiled
    """The reward from ``q = y C yᵀ`` and the point's posterior variance ``v = x · x``: ``q (σ̄² + R) / (v + R)``."""
    return max(q, 0.0) * (mean_variance + R) / (v + R)


@numba.njit(nogil=True, cache=True)
def _box_reward(x, y, frame, iz, iy, ix, anomaly, cache, filled, lon, lat, depth, radius_km, radius_m, R, mean_variance):  # pragma: no cover
    """``(E, B)`` °C²: :func:`_scaled` ``y C yᵀ`` at each point's cell and frame, filling the cell's ``C`` first if needed."""
    E, B, K = x.shape
    out = np.empty((E, B))
    for e in range(E):
        for b in range(B):
            z, yc, xc = iz[e, b], iy[e, b], ix[e, b]
            if not filled[z, yc, xc]:
                _fill_cell(z, yc, xc, anomaly, cache[z, yc, xc], lon, lat, depth, radius_km, radius_m, R, mean_variance)
                filled[z, yc, xc] = True
            v = 0.0
            for k in range(K):
                v += x[e, b, k] * x[e, b, k]
            out[e, b] = _scaled(_quadratic(cache[z, yc, xc, frame[e, b]], y[e, b], K), v, mean_variance[z, yc, xc], R)
    return out


@numba.njit(nogil=True, cache=True, parallel=True)
def _first_gains(anomaly, lon, lat, depth, radius_km, radius_m, R, mean_variance):  # pragma: no cover - compiled
    """``(T, L, H, W)``: :func:`_box_reward` of a first sample at every cell and frame (0 on land), cells in parallel."""
    T, L, H, W, K = anomaly.shape
    out = np.zeros((T, L, H, W))
    for cell in numba.prange(L * H * W):
        z, yc, xc = cell // (H * W), (cell // W) % H, cell % W
        if mean_variance[z, yc, xc] <= 0.0:
            continue
        box = np.empty((T, K * (K + 1) // 2))
        _fill_cell(z, yc, xc, anomaly, box, lon, lat, depth, radius_km, radius_m, R, mean_variance)
        for t in range(T):
            a = anomaly[t, z, yc, xc].astype(np.float64)
            out[t, z, yc, xc] = _scaled(_quadratic(box[t], a, K), a @ a, mean_variance[z, yc, xc], R)
    return out


def check_members(members: xr.DataArray, grid: xr.Dataset, path: str = "ensemble") -> xr.DataArray:
    """``members`` ``(member, time, depth, lat, lon)``, refused (an :class:`InputError` naming ``path``) unless it has at least 2
    members on ``grid``'s ``depth``, ``lat``, ``lon`` and a frame at each of its ``time`` (a field, or the coordinates of one)."""
    members = members.transpose("member", "time", "depth", "lat", "lon")
    if members.sizes["member"] < 2:
        raise InputError(f"{path}: has {members.sizes['member']} member; the info reward needs an ensemble of at least 2")
    for d in ("depth", "lat", "lon"):
        if members[d].size != grid[d].size or not np.allclose(members[d].values, grid[d].values, atol=1e-6):
            raise InputError(f"{path}: the ensemble's {d} grid ({members[d].size} values) differs from the forecast's ({grid[d].size}); "
                             "give an ensemble on the forecast's grid")
    missing = np.setdiff1d(grid.time.values, members.time.values)
    if missing.size:
        raise InputError(f"{path}: the ensemble ({members.time.values[0]} … {members.time.values[-1]}) has no frame at {missing.size} of the "
                         f"field's {grid.sizes['time']} frames (first: {missing[0]}); give an ensemble over the field's window and interval")
    return members


def info_variables(members: xr.DataArray, field: xr.Dataset, settings=None, path: str = "ensemble") -> dict:
    """``info_anomaly`` and ``info_gain`` for ``r_info`` (auvplan.env.info) from an ensemble
    ``(member, time, depth, lat, lon)`` in °C on the field's grid and frames (checked here: :func:`check_members`)."""
    settings = settings or InfoSettings()
    members = check_members(members, field, path)
    values = np.asarray(members.sel(time=field.time.values).values, np.float64)
    values = np.where(field["mask"].values.astype(bool), values, np.nan)
    anomaly = reduced_anomalies(values, settings.modes)
    gain = first_sample_gain(anomaly, field.lon.values, field.lat.values, field.depth.values, settings)
    gain = np.where(field["mask"].values.astype(bool), gain, np.nan)
    attrs = {"units": "degC2", "long_name": "error-variance reduction of a first sample (r_info before conditioning)",
             "taper": TAPER,
             "localization_km": settings.localization_km, "localization_m": settings.localization_m,
             "obs_error": settings.obs_error, "members": members.sizes["member"]}
    return {
        "info_anomaly": (("time", "depth", "lat", "lon", "mode"), anomaly,
                         {"units": "degC", "long_name": "ensemble anomalies on the leading EOFs, divided by sqrt(members - 1)"}),
        "info_gain": (("time", "depth", "lat", "lon"), gain.astype(np.float32), attrs),
    }
