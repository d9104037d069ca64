"""The value-of-information sampling reward ``r_info``: the drop in the prior ensemble's error
variance that a sample brings on top of the samples the fleet has already taken.

The approximation (see docs/environment.md, "r_info"):

* **Localisation: a boxcar of the filter's radii.** A sample at cell ``c`` informs the cells
  ``g`` with ``|Δnorth|, |Δeast| ≤ radius_km`` and ``|Δdepth| ≤ radius_m``, fully. The
  particle filter (and the LETKF) localise by tapering each observation's log-likelihood
  (R-localisation: error ``R / ρ``); with the prior variance ``σ²`` far above ``R`` (here
  ``σ² / R`` is 10–400) a tapered observation still informs a point almost fully wherever
  ``ρ > R / σ²``, i.e. over nearly the whole support of the taper. A Schur-tapered Kalman
  reduction (``ρ² P²``) promises ~10× less than the filter delivers and makes samples 25 km
  apart look independent (docs/results.md, "Value of information").
* **First sample: exact.** ``gain[k, c] = Σ_{t ≥ k} Σ_{g ∈ box(c)} P_{gt,ck}² / (P_{ck,ck} + R)``,
  the Kalman reduction of the summed error variance (°C²) over the frames from the arrival on
  (the filter carries increments forward, never back), from the ensemble's cross-time
  covariances; precomputed in ``auvplan prep --ensemble`` for every cell and frame.
* **Later samples: discounted by what the earlier ones already told about the sample point.**
  ``r = gain · φ(v) / φ(σ²)`` with ``φ(v) = v² / (v + R)`` and ``v`` the exact posterior variance
  at the sample point given the (up to :data:`MAX_LOCAL`, the nearest) earlier samples in its box, computed
  in sample space (an ``m × m`` Gram of their ensemble anomalies, all frames). It assumes the
  earlier samples shrink the covariances between the point and its box by the same factor as
  the point's own variance: exact for a repeat at the same point and frame, and for samples
  farther apart than the box.

Ensemble anomalies are kept on the leading ``modes`` EOFs of the ensemble (``a · a`` is the
ensemble variance explained by them), ``(T, L, H, W, K)`` float32, held once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import xarray as xr

from auvplan.errors import InputError
from auvplan.geo import KM_PER_DEG

MAX_LOCAL = 8  # earlier samples a reward conditions on (the nearest in its box)
REFERENCE_QUANTILE = 0.99  # r_info = 10 at this quantile of the first-sample gain over water (default scale)


@dataclass(frozen=True)
class InfoSettings:
    """How ``prep --ensemble`` builds the reward's tables.

    Attributes
    ----------
    localization_km, localization_m
        Half-widths of the box a sample informs (the filter's radii: km horizontally, m in depth).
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


def box_sum(values: np.ndarray, lon: np.ndarray, lat: np.ndarray, depth: np.ndarray, radius_km: float, radius_m: float) -> np.ndarray:
    """Sum of ``values`` ``(L, H, W, ...)`` over every cell's box (``|Δdepth| ≤ radius_m``,
    ``|Δnorth|, |Δeast| ≤ radius_km``, east–west cells measured at the centre cell's latitude)."""
    out = _window_sum(values, 0, *_depth_window(depth, radius_m))
    dy_km = float(np.diff(lat).mean()) * KM_PER_DEG if lat.size > 1 else np.inf
    half = int(np.floor(radius_km / dy_km + 1e-9))
    rows = np.arange(lat.size)
    out = _window_sum(out, 1, np.maximum(rows - half, 0), np.minimum(rows + half, lat.size - 1))
    dx_km = (float(np.diff(lon).mean()) if lon.size > 1 else np.inf) * KM_PER_DEG * np.cos(np.deg2rad(lat))
    cols = np.arange(lon.size)
    for y, width in enumerate(np.floor(radius_km / dx_km + 1e-9).astype(int)):
        out[:, y] = _window_sum(out[:, y], 1, np.maximum(cols - width, 0), np.minimum(cols + width, lon.size - 1))
    return out


def _depth_window(depth: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """First and last layer within ``radius_m`` of each layer."""
    near = np.abs(depth[:, None] - depth[None, :]) <= radius_m + 1e-9
    return near.argmax(axis=1), depth.size - 1 - near[:, ::-1].argmax(axis=1)


def _window_sum(values: np.ndarray, axis: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``out[i] = Σ_{j = lo[i]}^{hi[i]} values[j]`` along ``axis``."""
    moved = np.moveaxis(values, axis, 0)
    cumulative = np.concatenate([np.zeros((1,) + moved.shape[1:], moved.dtype), np.cumsum(moved, axis=0)])
    return np.moveaxis(cumulative[hi + 1] - cumulative[lo], 0, axis)


def first_sample_gain(anomaly: np.ndarray, lon, lat, depth, settings: InfoSettings) -> np.ndarray:
    """``(T, L, H, W)`` °C²: the Kalman reduction of the error variance summed over the frames from
    ``k`` on and the box around the cell, of one sample at each cell and frame ``k`` (module docstring)."""
    T, K = anomaly.shape[0], anomaly.shape[-1]
    gain = np.zeros(anomaly.shape[:-1])
    later = np.zeros(anomaly.shape[1:-1] + (K, K), np.float64)  # Σ_{t ≥ k} a_t a_tᵀ per cell
    R = settings.obs_error**2
    for k in range(T - 1, -1, -1):
        a = anomaly[k].astype(np.float64)
        later += a[..., :, None] * a[..., None, :]
        boxed = box_sum(later, lon, lat, depth, settings.localization_km, settings.localization_m)
        gain[k] = np.einsum("...i,...ij,...j->...", a, boxed, a) / (np.einsum("...i,...i->...", a, a) + R)
    return gain


@dataclass
class InfoTables:
    """What the environment needs: ``anomaly`` ``(T, L, H, W, K)``, ``gain`` ``(T, L, H, W)`` (°C²),
    the box half-widths and the observation error variance ``R`` (°C²)."""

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


class SampleMemory:
    """The samples each environment's fleet has taken this episode, and the reward of a new one.

    A sample's place is ``(east km at the equator, north km, depth m, cos lat)`` of its cell, the first
    three in units of the box's half-widths; east–west distances are measured at the new sample's
    latitude, as in :func:`box_sum`.
    """

    def __init__(self, tables: InfoTables, grid, n_envs: int, capacity: int):
        self.tables, self.grid = tables, grid
        self.where = np.zeros((n_envs, capacity, 4), np.float32)
        self.anomaly = np.zeros((n_envs, capacity, tables.anomaly.shape[-1]), np.float32)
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
        """Append one sample per environment (``(n_envs, 4)``, ``(n_envs, K)``), or ``n`` each (``(n_envs, n, ·)``)."""
        n = 1 if where.ndim == 2 else where.shape[1]
        rows = slice(self.count, self.count + n)
        self.where[:, rows], self.anomaly[:, rows] = where.reshape(self.where[:, rows].shape), anomaly.reshape(self.anomaly[:, rows].shape)
        self.count += n

    def posterior_variance(self, where: np.ndarray, anomaly: np.ndarray, seen: np.ndarray | None = None,
                           prior: np.ndarray | None = None) -> np.ndarray:
        """Variance at new sample points ``(n_envs, B, ·)`` given the earlier samples in their boxes: ``(n_envs, B)``.

        ``seen`` ``(B,)``: how many of the memory's samples each point is conditioned on (the first ones; default all).
        ``prior``: the points' prior variances ``a · a`` if already known.
        """
        prior = _prior_variance(anomaly) if prior is None else prior
        seen = np.full(where.shape[1], self.count, np.int64) if seen is None else np.minimum(seen, self.count).astype(np.int64)
        return _posterior_variance(where, anomaly, prior, self.where, self.anomaly, seen, self.tables.R, MAX_LOCAL)

    def reward(self, where: np.ndarray, anomaly: np.ndarray, index: tuple, seen: np.ndarray | None = None) -> np.ndarray:
        """``r_info`` (°C²) of new samples ``(n_envs, B, ·)`` given the memory (or its first ``seen`` ``(B,)`` samples):
        ``gain · φ(v) / φ(σ²)``."""
        prior = _prior_variance(anomaly)
        v = self.posterior_variance(where, anomaly, seen, prior)
        R = self.tables.R
        with np.errstate(invalid="ignore", divide="ignore"):
            shrink = np.where(prior > 0, (v**2 / (v + R)) / (prior**2 / (prior + R)), 0.0)
        return self.tables.gain[index] * shrink


def _prior_variance(anomaly: np.ndarray) -> np.ndarray:
    """``a · a`` of anomalies ``(E, B, K)``, float64 ``(E, B)`` (°C²)."""
    a = anomaly.astype(np.float64)
    return np.einsum("ebk,ebk->eb", a, a)


@numba.njit(nogil=True, cache=True)
def _posterior_variance(where, anomaly, prior, past_where, past_anomaly, seen, R, max_local):  # pragma: no cover - compiled
    """``(E, B)`` float64: the prior variance ``prior`` ``(E, B)`` of each new point ``where`` ``(E, B, 4)``, ``anomaly`` ``(E, B, K)``
    less what its (up to ``max_local``) nearest earlier samples in its box explain, ``pᵀ (G + R I)⁻¹ p`` with ``G`` their
    Gram and ``p`` their covariances with the point (a Cholesky solve). Point ``b`` sees the first ``seen[b]`` samples of
    ``past_where`` ``(E, M, 4)``, ``past_anomaly`` ``(E, M, K)``; nearest in box half-widths (east–west at its latitude),
    ties to the earlier sample."""
    E, B, K = anomaly.shape
    out = np.empty((E, B))
    chosen, reach = np.empty(max_local, np.int64), np.empty(max_local)
    chol, p = np.empty((max_local, max_local)), np.empty(max_local)
    for e in range(E):
        for b in range(B):
            x = where[e, b]
            n = 0
            for j in range(seen[b]):
                r = max(abs(x[0] - past_where[e, j, 0]) * x[3], abs(x[1] - past_where[e, j, 1]), abs(x[2] - past_where[e, j, 2]))
                if r > 1.0 + 1e-6 or (n == max_local and r >= reach[n - 1]):
                    continue
                i = min(n, max_local - 1)  # insert, keeping the list sorted by reach (a full list drops its farthest)
                while i > 0 and reach[i - 1] > r:
                    reach[i], chosen[i] = reach[i - 1], chosen[i - 1]
                    i -= 1
                reach[i], chosen[i] = r, j
                n = min(n + 1, max_local)
            explained = 0.0
            for i in range(n):  # row i of the Cholesky factor of G + R I, and the forward solve for p
                ai = past_anomaly[e, chosen[i]]
                for j in range(i + 1):
                    aj = past_anomaly[e, chosen[j]]
                    g = R if i == j else 0.0
                    for k in range(K):
                        g += np.float64(ai[k]) * np.float64(aj[k])
                    for m in range(j):
                        g -= chol[i, m] * chol[j, m]
                    chol[i, j] = np.sqrt(g) if i == j else g / chol[j, j]
                c = 0.0
                for k in range(K):
                    c += np.float64(ai[k]) * np.float64(anomaly[e, b, k])
                for m in range(i):
                    c -= chol[i, m] * p[m]
                p[i] = c / chol[i, i]
                explained += p[i] ** 2
            out[e, b] = max(prior[e, b] - explained, 0.0)
    return out


def info_variables(members: xr.DataArray, field: xr.Dataset, settings=None, path: str = "ensemble") -> dict:
    """``info_anomaly`` and ``info_gain`` for ``r_info`` (auvplan.env.info) from an ensemble
    ``(member, time, depth, lat, lon)`` in °C on the field's grid and frames (checked here)."""
    settings = settings or InfoSettings()
    members = members.transpose("member", "time", "depth", "lat", "lon")
    if members.sizes["member"] < 2:
        raise InputError(f"{path}: has {members.sizes['member']} member; the info reward needs an ensemble of at least 2")
    for d in ("depth", "lat", "lon"):
        if members[d].size != field[d].size or not np.allclose(members[d].values, field[d].values, atol=1e-6):
            raise InputError(f"{path}: the ensemble's {d} grid ({members[d].size} values) differs from the forecast's ({field[d].size}); "
                             "give an ensemble on the forecast's grid")
    missing = np.setdiff1d(field.time.values, members.time.values)
    if missing.size:
        raise InputError(f"{path}: the ensemble ({members.time.values[0]} … {members.time.values[-1]}) has no frame at {missing.size} of the "
                         f"field's {field.sizes['time']} frames (first: {missing[0]}); give an ensemble over the field's window and interval")
    values = np.asarray(members.sel(time=field.time.values).values, np.float64)
    values = np.where(field["mask"].values.astype(bool), values, np.nan)
    anomaly = reduced_anomalies(values, settings.modes)
    gain = first_sample_gain(anomaly, field.lon.values, field.lat.values, field.depth.values, settings)
    gain = np.where(field["mask"].values.astype(bool), gain, np.nan)
    attrs = {"units": "degC2", "long_name": "error-variance reduction of a first sample (r_info before conditioning)",
             "localization_km": settings.localization_km, "localization_m": settings.localization_m,
             "obs_error": settings.obs_error, "members": members.sizes["member"]}
    return {
        "info_anomaly": (("time", "depth", "lat", "lon", "mode"), anomaly,
                         {"units": "degC", "long_name": "ensemble anomalies on the leading EOFs, divided by sqrt(members - 1)"}),
        "info_gain": (("time", "depth", "lat", "lon"), gain.astype(np.float32), attrs),
    }
