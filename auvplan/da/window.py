"""The assimilation window: analyse each frame's samples, carry the correction to the next frame.

::

    frames     0      1      2    ...    20       (prior ensemble: N members, 6 h apart)
    obs        y_0    y_1    y_2  ...    y_20     (samples assigned to the nearest frame)
    analysis   a_0 ─► a_1 ─► a_2  ...    a_20
                 M(a_0 − p_0) added to p_1 → background of frame 1, and so on

With propagation (the default), the increment ``a_k − p_k`` of each member is advected with
that member's currents by the tracer model (:mod:`auvplan.ocean.model`) and added to the
member's prior at the next frame. For the linear tracer model this equals running the model
from the analysis, and it keeps every other process of the prior run (the diurnal heating,
for one). Without propagation each frame is analysed from its prior alone.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from auvplan.da.inflation import InnovationStats, inflated, relax_to_prior_spread
from auvplan.da.kernels import background_at, frame_moments
from auvplan.da.localize import ocean_taper
from auvplan.da.methods import Filter, LocalParticleFilter, name_of
from auvplan.da.observe import Sensor, WaterSampler
from auvplan.ocean.model import OceanGrid, TracerModel
from auvplan.parallel import Frames, compute, map_items, n_workers


@dataclass(frozen=True)
class Observations:
    """Point observations: ``time`` (datetime64), ``depth`` (m), ``lat``, ``lon`` (degrees), ``value`` (°C), all ``(p,)``."""

    time: np.ndarray
    depth: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    value: np.ndarray

    def frames(self, times: np.ndarray) -> np.ndarray:
        """Index of the nearest analysis time for each observation."""
        stamps = times.astype("datetime64[s]").astype(np.int64)
        own = self.time.astype("datetime64[s]").astype(np.int64)
        return np.abs(own[:, None] - stamps[None, :]).argmin(axis=1)

    def digest(self) -> str:
        """SHA-256 of the samples (times, positions and values): the same path set, however its files are named."""
        import hashlib

        parts = (self.time.astype("datetime64[s]").astype(np.int64), *(np.asarray(a, np.float64) for a in (self.depth, self.lat, self.lon,
                                                                                                             self.value)))
        return hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in parts)).hexdigest()


@dataclass(frozen=True)
class Settings:
    """The window's settings: the ``filter`` (one of :data:`auvplan.da.methods.FILTERS`, with its parameters),
    ``propagation`` (carry each frame's increment to the next with the tracer model) and the ``sensor`` that takes
    the samples a twin experiment simulates (paths without ``temp_obs``, twins, ``cycle``) — not the filter's R."""

    filter: Filter = field(default_factory=LocalParticleFilter)
    propagation: bool = True
    sensor: Sensor = field(default_factory=Sensor)

    def problems(self) -> list[str]:
        """The filter's and the sensor's problems (see :meth:`Filter.problems`, :meth:`Sensor.problems`)."""
        return self.filter.problems() + [f"sensor.{p}" for p in self.sensor.problems()]

    def options(self) -> dict:
        """Flat ``{"method": name, **filter parameters, "propagation": …, "sensor": {…}}``, as provenance records them."""
        return {"method": name_of(self.filter), **dataclasses.asdict(self.filter), "propagation": self.propagation,
                "sensor": dataclasses.asdict(self.sensor)}


@dataclass
class CycleResult:
    """Means, spreads and diagnostics of one window; arrays ``(T, L, H, W)`` unless noted."""

    mean: np.ndarray
    spread: np.ndarray
    prior_mean: np.ndarray
    ess: np.ndarray  # (T,)
    obs_frame: np.ndarray  # (p,)
    obs_background: np.ndarray  # (p,) background mean at the observations
    obs_analysis: np.ndarray  # (p,)
    final_increment: np.ndarray | None = None  # (N, water cells): analysis − prior at the last frame
    members: np.ndarray | None = None  # (T, N, water cells) float32, the analysis members (with keep_members)


def run_window(prior: xr.Dataset, obs: Observations, settings: Settings, rng: np.random.Generator, on_frame=None,
               initial_increment: np.ndarray | None = None, client=None, keep_members: bool = False) -> CycleResult:
    """Assimilate ``obs`` into ``prior`` (``temp(member, time, depth, lat, lon)``, optional ``u``, ``v``).

    ``initial_increment`` ``(N, water cells)`` is a correction already carried into the first
    frame (the previous window's ``final_increment``, advected one more step by the caller);
    with no observations the result's ``mean`` is then the re-forecast from that correction.
    The prior may be dask-backed: it is read one frame at a time. With a ``distributed``
    ``client``, local analyses (blocks of points) and propagation (blocks of members) run on
    its workers, with the same result. With ``keep_members`` the result also holds every frame's
    analysis members (with no observations: the forecast members with the carried correction).
    """
    prior = prior.transpose("member", "time", "depth", "lat", "lon")
    temp = prior.temp
    times, N, T = temp.time.values, temp.sizes["member"], temp.sizes["time"]
    axes = tuple(temp[d].values for d in ("depth", "lat", "lon"))
    water = compute(np.isfinite(temp.data).all(axis=(0, 1)))
    # increments are smooth on the localisation scale: bilinear look-back, one step per frame
    grid = OceanGrid(axes[2], axes[1], axes[0], water)
    model = TracerModel(grid, kappa_h=0.0, max_dt=21600.0, interpolation="linear") if settings.propagation else None
    _check_inside(obs, temp)
    frame_of = obs.frames(times)
    out = CycleResult(*(np.full((T,) + water.shape, np.nan) for _ in range(3)), np.full(T, float(N)), frame_of,
                      np.full(obs.value.shape, np.nan), np.full(obs.value.shape, np.nan))
    cells = np.flatnonzero(water)
    increment = np.zeros((N, cells.size), np.float32) if initial_increment is None else initial_increment
    frames = {name: Frames(prior[name].data) for name in ("temp", "u", "v") if name in prior}
    active = initial_increment is not None  # is any increment non-zero yet?
    innovations = InnovationStats() if settings.filter.adaptive_inflation else None
    if keep_members:
        out.members = np.empty((T, N, cells.size), np.float32)
    for k in range(T):
        prior_k = frames["temp"][k].reshape(N, -1)  # [N, L·H·W]: a view of the in-memory prior
        background = background_at(prior_k, cells, increment)  # [N, n]
        chosen = np.flatnonzero(frame_of == k)
        analysis = background
        if chosen.size:
            observe = WaterSampler(axes, water, obs.depth[chosen], obs.lat[chosen], obs.lon[chosen])
            hx = observe(background)
            if innovations is not None:
                innovations.add(hx, obs.value[chosen], settings.filter.variances(chosen.size))
                change = innovations.step()
                background, hx = inflated(background, change), inflated(hx, change)
            analysis, out.ess[k] = _analyse(settings.filter, background, hx, grid, obs, chosen, rng, client)
            out.obs_background[chosen] = hx.mean(axis=0)
            out.obs_analysis[chosen] = observe(analysis).mean(axis=0)
            active = True
        increment = _store(out, k, analysis, prior_k, cells, water)
        if keep_members:
            out.members[k] = analysis
        if k == T - 1:
            out.final_increment = analysis - prior_k[:, cells]
        elif model is None:
            increment = np.zeros_like(increment)  # frames analysed independently
        elif active:
            increment = _advect(model, increment, frames, k, float((times[k + 1] - times[k]) / np.timedelta64(1, "s")), client)
        if on_frame is not None:
            on_frame(k)
    return out


def no_observations() -> Observations:
    """An empty set of observations."""
    empty = np.zeros(0)
    return Observations(np.zeros(0, "datetime64[ns]"), empty, empty, empty, empty)


def _check_inside(obs: Observations, temp: xr.DataArray) -> None:
    """Observations must lie in the prior's domain (half a cell of slack) and window (half a frame; any time for a
    prior of one frame)."""
    from auvplan.errors import InputError

    if obs.value.size == 0:
        return
    for name, values in (("lon", obs.lon), ("lat", obs.lat)):
        axis = temp[name].values
        half = 0.5 * float(np.diff(axis).mean()) if axis.size > 1 else 0.0
        outside = (values < axis[0] - half) | (values > axis[-1] + half)
        if outside.any():
            raise InputError(f"{outside.sum()} samples lie outside the prior's {name} range {axis[0]:.3f}..{axis[-1]:.3f}")
    if (obs.depth < 0).any() or (obs.depth > temp.depth.values[-1]).any():
        raise InputError(f"samples lie outside the prior's depth range 0..{temp.depth.values[-1]:.0f} m")
    times = temp.time.values
    if times.size == 1:
        return  # a snapshot ensemble: every sample is analysed at its one time
    half_frame = (times[1] - times[0]) / 2
    late = (obs.time < times[0] - half_frame) | (obs.time > times[-1] + half_frame)
    if late.any():
        raise InputError(f"{late.sum()} samples lie outside the prior's window {times[0]} … {times[-1]}")


def _analyse(method: Filter, background, hx, grid: OceanGrid, obs: Observations, chosen, rng, client=None) -> tuple[np.ndarray, float]:
    """One analysis step: the analysis ``(N, n)`` (relaxed to the prior spread by the filter's ``rtps``) and its ESS;
    localised filters get the taper of their radii on ``grid``."""
    taper = None
    if method.localised:
        taper = ocean_taper(grid, obs.lon[chosen], obs.lat[chosen], obs.depth[chosen], *method.radii())
    analysis, ess = method.analyse(background, hx, obs.value[chosen], taper, rng, client)
    return relax_to_prior_spread(background, analysis, method.rtps), ess


def _store(out: CycleResult, k: int, analysis: np.ndarray, prior_k: np.ndarray, cells: np.ndarray, water: np.ndarray) -> np.ndarray:
    """Store the mean and spread (ddof 1) of the analysis and the mean of the prior ``(N, L·H·W)`` at frame ``k``'s water
    ``cells``; return the increment ``analysis − prior`` as float32 ``(N, n)``."""
    out.mean[k][water], out.spread[k][water], out.prior_mean[k][water], increment = frame_moments(np.ascontiguousarray(analysis), prior_k, cells)
    return increment


def _advect(model: TracerModel, increment: np.ndarray, frames: dict, k: int, seconds: float, client=None) -> np.ndarray:
    """Carry each member's increment ``(N, n)`` from frame k to k+1 (``seconds`` later) with its currents (mean of
    the two frames; none without ``u``, ``v``); blocks of members run on the ``client``'s workers when one is given."""
    if "u" in frames and "v" in frames:
        currents = [frames[name][j] for name in ("u", "v") for j in (k, k + 1)]
    else:
        currents = [np.zeros((increment.shape[0], *model.grid.mask.shape), np.float32)] * 4
    bounds = np.linspace(0, increment.shape[0], n_workers(client) + 1).astype(int)
    blocks = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    items = [(increment[b], *(c[b] for c in currents)) for b in blocks]
    advected = map_items(client, _advect_members, items, model, seconds)
    return advected[0] if len(advected) == 1 else np.concatenate(advected)


def _advect_members(item, model: TracerModel, seconds: float) -> np.ndarray:
    """One block of members' increments ``(m, n)`` advected by their currents: ``(m, n)`` float32."""
    values, u_now, u_later, v_now, v_later = item
    return model.advect_water(values, (u_now, u_later), (v_now, v_later), seconds)


def layer_rmse(mean: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``(T, L)`` RMSE over the water of each frame and layer."""
    return np.sqrt(np.nanmean((mean - truth) ** 2, axis=(-2, -1)))


def layer_spread(spread: np.ndarray) -> np.ndarray:
    """``(T, L)`` root mean ensemble variance over the water of each frame and layer, from the spread ``(T, L, H, W)``."""
    return np.sqrt(np.nanmean(spread**2, axis=(-2, -1)))


def rmse_over_spread(mean: np.ndarray, spread: np.ndarray, truth: np.ndarray) -> float:
    """Calibration over every water value: RMSE of ``mean`` against ``truth`` over the root mean variance ``spread``
    (≈ 1 calibrated, > 1 over-confident); each ``(T, L, H, W)``. NaN for an ensemble without spread (its members all alike)."""
    water = np.isfinite(mean) & np.isfinite(truth) & np.isfinite(spread)
    variance = np.mean(spread[water] ** 2)
    return float(np.sqrt(np.mean((mean[water] - truth[water]) ** 2) / variance)) if variance > 0 else float("nan")


def score(mean: np.ndarray, truth: np.ndarray) -> float:
    """The paper's score: per layer the RMSE over all analysis steps and water cells, averaged over layers."""
    per_layer = np.sqrt(np.nanmean(np.moveaxis((mean - truth) ** 2, 1, 0).reshape(mean.shape[1], -1), axis=1))
    return float(np.nanmean(per_layer))
