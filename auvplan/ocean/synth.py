"""A synthetic South China Sea for July: nature run, forecast, ensemble and currents.

The ingredients, each a small function with its parameters in :class:`SynthConfig`:

* **bathymetry** – the real 1/12° relief shipped in ``ocean/data`` (shelf, slope, deep basin,
  the Paracel island cell), averaged onto the grid; a layer is water where its depth lies
  above the seabed;
* **stratification** – a representative summer profile: ~29 °C mixed layer, thermocline
  50–150 m, ~4.5 °C at 1000 m, ~2.4 °C below 2500 m;
* **mesoscale eddies** – Gaussian sea-surface-height anomalies of 50–150 km radius and
  0.1–0.3 m amplitude in deep water, drifting westward a few km/day; each displaces the
  isotherms by ``ssh·g/g'`` (tens of metres), warm (anticyclonic) or cold (cyclonic);
* **currents** – geostrophic from the SSH, ``u = −(g/f) ∂η/∂y``, ``v = (g/f) ∂η/∂x``,
  decaying with depth as ``exp(−z/D)``, plus the barotropic westward drift that carries the
  eddies: so currents and temperature belong together;
* **time evolution** – :class:`~auvplan.ocean.model.TracerModel` advects the initial state
  with these currents; a diurnal heating source warms the top metres by day;
* **forecast error** – the forecast's eddies are the truth's with positions off by tens of
  km, amplitudes, radii and drift off by tens of per cent, and a thermocline bias; the
  ensemble members perturb the forecast's eddies with the same error distribution.

Two natures (``SynthConfig.nature``, :data:`auvplan.choices.NATURES`):

* ``identical`` – the truth is the forecast system's own model run from the truth's eddies,
  so it is statistically one more member (an identical twin);
* ``fraternal`` – the truth is a nature run the forecast system does not have
  (:class:`NatureConfig`, :func:`nature_run`): the same mesoscale eddies, run on a grid
  ``refinement`` times finer and averaged onto the output grid, with features absent from
  the forecast and every member (small eddies, a meandering front, filaments, a mixed-layer
  current, another diurnal cycle) and its own diffusivity. Forecast, ensemble and currents
  are the identical world's, bit for bit, so the same plans can be scored against both truths.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from importlib.resources import files
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
from scipy.interpolate import PchipInterpolator

from auvplan.choices import NATURES
from auvplan.geo import KM_PER_DEG
from auvplan.ocean.model import OceanGrid, TracerModel

GRAVITY = 9.81  # m s-2
OMEGA = 7.2921e-5  # s-1

# Representative South China Sea summer profile (depth m, °C), smooth and monotone.
PROFILE_DEPTH = np.array([0, 20, 35, 50, 75, 100, 150, 200, 300, 500, 800, 1000, 1500, 2000, 2500, 3000, 5000.0])
PROFILE_TEMP = np.array([29.3, 29.1, 28.6, 27.4, 24.6, 21.6, 17.2, 14.6, 11.2, 8.1, 5.6, 4.6, 3.2, 2.6, 2.4, 2.35, 2.3])


@dataclass(frozen=True)
class NatureConfig:
    """What the fraternal nature run has that the forecast system lacks (docs/synthetic-ocean.md).

    Attributes
    ----------
    refinement : int
        The nature run's grid is this many times finer than the output grid in lon and lat;
        its cells are averaged onto the output grid (representativeness error).
    kappa_h : float
        The nature run's horizontal diffusivity, m² s-1 (a finer model diffuses less).
    small_eddies : int
        Sub-mesoscale eddies in the region that no forecast or member has.
    small_radius_km, small_ssh_m : tuple of float
        Ranges of their e-folding radius and |SSH amplitude|.
    upwelling_displacement_m, upwelling_width_km, upwelling_sst : float
        A meandering upwelling (or downwelling) filament across the region, bounded by a front on
        each flank: the thermocline is raised (or lowered) by ``upwelling_displacement_m`` along its
        axis, falling off as sech² over ``upwelling_width_km``, the mixed layer cooled (or warmed) by
        ``upwelling_sst`` °C.
    unresolved_displacement_m, unresolved_scale_km, unresolved_sst : float
        Unresolved variability (sub-mesoscale heave, internal waves): a random field of
        thermocline displacement (std, m) and mixed-layer anomaly (std, °C) with a Gaussian
        correlation scale, stirred by the currents into filaments.
    mixed_layer_current : float
        Speed of a wind-driven surface current of random direction, m s-1, decaying over
        ``mixed_layer_depth_m``: a drift of the upper ocean that the forecast system lacks.
    mixed_layer_depth_m : float
        e-folding depth of that current, m.
    diurnal_amplitude, diurnal_depth_m, diurnal_peak_h : float
        The nature's diurnal cycle: half range at the surface (°C), e-folding depth (m) and the
        local solar hour of peak heating (the forecast system's: 0.3 °C, 8 m, 14 h).
    """

    refinement: int = 3
    kappa_h: float = 15.0
    small_eddies: int = 16
    small_radius_km: tuple[float, float] = (15.0, 35.0)
    small_ssh_m: tuple[float, float] = (0.05, 0.15)
    upwelling_displacement_m: float = 12.0
    upwelling_width_km: float = 20.0
    upwelling_sst: float = 0.3
    unresolved_displacement_m: float = 14.0
    unresolved_scale_km: float = 20.0
    unresolved_sst: float = 0.15
    mixed_layer_current: float = 0.08
    mixed_layer_depth_m: float = 30.0
    diurnal_amplitude: float = 0.45
    diurnal_depth_m: float = 12.0
    diurnal_peak_h: float = 15.0

    def problems(self) -> list[str]:
        """Values out of range, each message starting with its key."""
        checks = [("refinement", isinstance(self.refinement, int) and 1 <= self.refinement <= 8, "must be an integer between 1 and 8")]
        checks += [(key, np.isfinite(getattr(self, key)) and getattr(self, key) >= 0, "must be a non-negative number")
                   for key in ("kappa_h", "upwelling_displacement_m", "upwelling_width_km", "upwelling_sst", "unresolved_displacement_m",
                               "unresolved_scale_km", "unresolved_sst", "mixed_layer_current", "mixed_layer_depth_m",
                               "diurnal_amplitude", "diurnal_depth_m")]
        return [f"{key}: {message}, got {getattr(self, key)}" for key, ok, message in checks if not ok]


@dataclass(frozen=True)
class SynthConfig:
    """Every parameter of the synthetic ocean (units in the names or docs).

    Attributes
    ----------
    seed : int
        Seed of the one ``numpy.random.Generator`` behind every draw.
    resolution : float
        Grid spacing of forecast, truth and ensemble, degrees (1/6 as POM in the paper).
    layers, members : int
        Depth layers; ensemble members.
    lon_range, lat_range : tuple of float
        The region, degrees (the paper: 112–117° E, 15–20° N).
    start : str
        First frame (ISO time).
    hours : float
        Length of the window, h (the paper: 120 h = 21 frames of 6 h).
    forecast_step_h, truth_step_h, currents_step_h : float
        Frame spacing of forecast.nc (12 h, 11 frames), truth.nc and ensemble.nc (6 h),
        currents.nc (24 h).
    currents_resolution : float
        Grid spacing of currents.nc, degrees (1/10° like CORAv2), on a region 0.5° wider.
    n_eddies : int
        Mesoscale eddies in and around the region.
    eddy_radius_km, eddy_ssh_m, drift_kmday : tuple of float
        Ranges of the eddy e-folding radius, |SSH amplitude| and westward drift speed.
    reduced_gravity : float
        g' (m s-2) converting SSH into thermocline displacement ``ssh·g/g'``.
    velocity_decay_m : float
        e-folding depth of the geostrophic currents.
    sst_per_ssh : float
        Surface temperature anomaly per metre of SSH, °C m-1.
    diurnal_amplitude : float
        Half the diurnal range at the surface, °C; decays over ``diurnal_depth_m``.
    position_error_km, amplitude_error, radius_error, drift_error, thermocline_bias_m : float
        Forecast error model: std of eddy position (km, per axis), relative amplitude,
        relative radius, relative drift, and the thermocline depth bias (m).
    kappa_h : float
        Horizontal diffusivity of the tracer model, m² s-1.
    twins : int
        Members held out of the ensemble (twins.nc): drawn by the same error law from a generator of their own
        (:data:`TWIN_STREAM`, so the ensemble is the same with or without them), the twin truths of a leak-free twin
        experiment (``assimilate --twin-truths``).
    nature : str
        ``"identical"`` (the truth is one more run of the forecast system) or ``"fraternal"``
        (a nature run the forecast system does not have; :class:`NatureConfig`).
    fraternal : NatureConfig
        The fraternal nature run's own physics and features (used with ``nature="fraternal"``).
    """

    seed: int = 0
    resolution: float = 1 / 6
    layers: int = 32
    members: int = 32
    lon_range: tuple[float, float] = (112.0, 117.0)
    lat_range: tuple[float, float] = (15.0, 20.0)
    start: str = "2021-07-01T00:00"
    hours: float = 120.0
    forecast_step_h: float = 12.0
    truth_step_h: float = 6.0
    currents_step_h: float = 24.0
    currents_resolution: float = 0.1
    n_eddies: int = 6
    eddy_radius_km: tuple[float, float] = (50.0, 150.0)
    eddy_ssh_m: tuple[float, float] = (0.10, 0.30)
    drift_kmday: tuple[float, float] = (2.0, 6.0)
    reduced_gravity: float = 0.03
    velocity_decay_m: float = 500.0
    sst_per_ssh: float = 2.0
    diurnal_amplitude: float = 0.3
    diurnal_depth_m: float = 8.0
    position_error_km: float = 25.0
    amplitude_error: float = 0.25
    radius_error: float = 0.15
    drift_error: float = 0.3
    thermocline_bias_m: float = 5.0
    kappa_h: float = 50.0
    twins: int = 0
    nature: str = "identical"
    fraternal: NatureConfig = field(default_factory=lambda: NatureConfig())

    def problems(self) -> list[str]:
        """Values out of range, each message starting with its key (see :mod:`auvplan.schema`)."""
        checks = [
            ("resolution", 0.01 <= self.resolution <= 1.0, f"must be between 0.01 and 1 degree, got {self.resolution}"),
            ("layers", 2 <= self.layers <= 200, f"must be between 2 and 200, got {self.layers}"),
            ("members", 1 <= self.members <= 1000, f"must be between 1 and 1000, got {self.members}"),
            ("hours", self.forecast_step_h <= self.hours <= 24 * 366,
             f"must be between {self.forecast_step_h:g} h (two forecast frames) and a year, got {self.hours}"),
            ("twins", 0 <= self.twins <= 1000, f"must be between 0 and 1000, got {self.twins}"),
            ("nature", self.nature in NATURES, f"must be one of {', '.join(NATURES)}, got '{self.nature}'"),
        ]
        return [f"{key}: {message}" for key, ok, message in checks if not ok] + [f"fraternal.{p}" for p in self.fraternal.problems()]


@dataclass
class Eddies:
    """Eddy parameters, vectorised over a leading set dimension ``S`` (truth, forecast, members).

    Attributes
    ----------
    lon, lat : (S, E) centre at the first frame, degrees
    radius_km : (S, E) e-folding radius
    ssh_m : (S, E) signed SSH amplitude (+ anticyclonic, warm)
    drift_ms : (S, 2) eastward and northward drift of the whole eddy field, m s-1
    bias_m : (S,) thermocline depth bias (positive deeper)
    """

    lon: np.ndarray
    lat: np.ndarray
    radius_km: np.ndarray
    ssh_m: np.ndarray
    drift_ms: np.ndarray
    bias_m: np.ndarray

    def joined(self, other: Eddies) -> Eddies:
        """These eddies and ``other``'s in one field, with this field's drift and bias."""
        def both(a, b):
            return np.concatenate([a, b], axis=-1)

        return Eddies(both(self.lon, other.lon), both(self.lat, other.lat), both(self.radius_km, other.radius_km),
                      both(self.ssh_m, other.ssh_m), self.drift_ms, self.bias_m)

    def centres(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Eddy centres (lon, lat), degrees, after ``t_s`` seconds of drift."""
        dy_deg = self.drift_ms[:, 1:2] * t_s / 1000.0 / KM_PER_DEG
        dx_deg = self.drift_ms[:, 0:1] * t_s / 1000.0 / (KM_PER_DEG * np.cos(np.deg2rad(self.lat)))
        return self.lon + dx_deg, self.lat + dy_deg


def layer_depths(layers: int) -> np.ndarray:
    """POM-like layer depths, m: 25/32 of the layers evenly over 0–120 m, the rest geometric from 160 to 4000 m.

    The surface-heavy spacing mirrors POM's sigma layers, which crowd towards the surface, and
    keeps the paper's start layers (up to layer 25 on the 140 m shelf edge) in the water. A column that
    reaches 4000 m steps down to it over at least ``min(layers // 2, 7)`` layers (as many as 32 layers
    have), so that a coarse one does not leap from 160 m to 4000 m: 8 layers are 0, 40, 80, 120, 160,
    468, 1368 and 4000 m.
    """
    n_upper = min(layers, max(2, round(layers * 25 / 32)))
    if layers - n_upper >= 2:
        n_upper = min(n_upper, layers - min(layers // 2, 7))
    upper = np.linspace(0.0, 120.0, n_upper)
    return np.concatenate([upper, np.geomspace(160.0, 4000.0, layers - n_upper)])


def stratification(depth: np.ndarray) -> np.ndarray:
    """Undisturbed temperature at ``depth`` (m), °C."""
    return PchipInterpolator(PROFILE_DEPTH, PROFILE_TEMP, extrapolate=True)(np.clip(depth, 0.0, PROFILE_DEPTH[-1]))


def bathymetry_path() -> Path:
    """The 1/12° South China Sea bathymetry shipped with the package (CC0)."""
    return Path(str(files("auvplan.ocean") / "data" / "scs_bathymetry.nc"))


def seabed_depth(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Seabed depth (m, 0 on land) on a lon/lat grid: mean over the 1/12° cells in each grid cell.

    A grid cell is land if any 1/12° cell inside it is land, so the single Paracel island
    cell survives coarsening (navigation errs on the safe side).
    """
    with xr.open_dataset(bathymetry_path()) as src:
        elevation = src.elevation.values.astype(float)
        src_lon, src_lat = src.lon.values, src.lat.values
    depth = np.clip(-elevation, 0.0, None)
    land = (elevation >= 0).astype(float)
    a_lat, a_lon = _footprints(src_lat, lat), _footprints(src_lon, lon)
    count = a_lat @ np.ones_like(depth) @ a_lon.T
    mean_depth = (a_lat @ depth @ a_lon.T) / count
    any_land = (a_lat @ land @ a_lon.T) > 0
    return np.where(any_land, 0.0, mean_depth)


def _footprints(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(n_dst, n_src) 0/1 matrix: the source points within half a target cell (nearest if none)."""
    half = 0.5 * (np.diff(dst).mean() if dst.size > 1 else 1.0)
    inside = (np.abs(src[None, :] - dst[:, None]) <= half + 1e-9).astype(float)
    nearest = np.abs(src[None, :] - dst[:, None]).argmin(axis=1)
    empty = inside.sum(axis=1) == 0
    inside[np.flatnonzero(empty), nearest[empty]] = 1.0
    return inside


def grid_axes(lon_range, lat_range, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Ascending lon and lat cell centres spanning the ranges, ends included."""
    n_lon = int(round((lon_range[1] - lon_range[0]) / resolution)) + 1
    n_lat = int(round((lat_range[1] - lat_range[0]) / resolution)) + 1
    return np.linspace(*lon_range, n_lon), np.linspace(*lat_range, n_lat)


def make_grid(lon: np.ndarray, lat: np.ndarray, depth: np.ndarray) -> OceanGrid:
    """:class:`OceanGrid` whose water is every layer above the seabed."""
    seabed = seabed_depth(lon, lat)
    mask = depth[:, None, None] < seabed[None]
    return OceanGrid(lon=lon, lat=lat, depth=depth, mask=mask)


def draw_truth_eddies(config: SynthConfig, rng: np.random.Generator) -> Eddies:
    """Eddies of the nature run: deep-water centres, non-overlapping, random sign."""
    lon_lo, lon_hi = config.lon_range[0] - 0.5, config.lon_range[1] + 0.5
    lat_lo, lat_hi = config.lat_range[0] - 0.5, config.lat_range[1] + 0.5
    coarse_lon, coarse_lat = np.linspace(lon_lo, lon_hi, 25), np.linspace(lat_lo, lat_hi, 25)
    seabed = seabed_depth(coarse_lon, coarse_lat)
    centres, radii = [], []
    for _ in range(200 * config.n_eddies):
        if len(centres) == config.n_eddies:
            break
        lon, lat = rng.uniform(lon_lo, lon_hi), rng.uniform(lat_lo, lat_hi)
        radius = rng.uniform(*config.eddy_radius_km)
        deep = seabed[np.abs(coarse_lat - lat).argmin(), np.abs(coarse_lon - lon).argmin()] > 1000.0
        apart = all(_distance_km(lon, lat, *c) > 1.5 * (radius + r) for c, r in zip(centres, radii))
        if deep and apart:
            centres.append((lon, lat))
            radii.append(radius)
    n = len(centres)
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    drift_east = -rng.uniform(*config.drift_kmday) / 86.4
    drift_north = rng.uniform(-1.5, 1.5) / 86.4
    return Eddies(
        lon=np.array([[c[0] for c in centres]]),
        lat=np.array([[c[1] for c in centres]]),
        radius_km=np.array([radii]),
        ssh_m=(sign * rng.uniform(*config.eddy_ssh_m, n))[None],
        drift_ms=np.array([[drift_east, drift_north]]),
        bias_m=np.zeros(1),
    )


def _distance_km(lon1, lat1, lon2, lat2) -> float:
    dx = (lon1 - lon2) * KM_PER_DEG * np.cos(np.deg2rad(0.5 * (lat1 + lat2)))
    return float(np.hypot(dx, (lat1 - lat2) * KM_PER_DEG))


def perturb(eddies: Eddies, n: int, config: SynthConfig, rng: np.random.Generator) -> Eddies:
    """``n`` perturbed copies of the single eddy set ``eddies``, with the forecast error model."""
    shape = (n, eddies.lon.shape[1])
    dlat = rng.normal(0.0, config.position_error_km, shape) / KM_PER_DEG
    dlon = rng.normal(0.0, config.position_error_km, shape) / (KM_PER_DEG * np.cos(np.deg2rad(eddies.lat)))
    return Eddies(
        lon=eddies.lon + dlon,
        lat=eddies.lat + dlat,
        radius_km=eddies.radius_km * np.clip(1 + rng.normal(0.0, config.radius_error, shape), 0.5, 1.5),
        ssh_m=eddies.ssh_m * np.clip(1 + rng.normal(0.0, config.amplitude_error, shape), 0.2, 1.8),
        drift_ms=eddies.drift_ms * np.clip(1 + rng.normal(0.0, config.drift_error, (n, 2)), 0.0, 2.0),
        bias_m=eddies.bias_m + rng.normal(0.0, config.thermocline_bias_m, n),
    )


def _gaussians(eddies: Eddies, lon: np.ndarray, lat: np.ndarray, t_s: float):
    """Per-eddy Gaussian shape and its east/north distances: each ``(S, E, ny, nx)`` (km for distances)."""
    clon, clat = eddies.centres(t_s)
    x_km = (lon[None, None, None, :] - clon[..., None, None]) * KM_PER_DEG * np.cos(np.deg2rad(lat))[None, None, :, None]
    y_km = (lat[None, None, :, None] - clat[..., None, None]) * KM_PER_DEG
    radius = eddies.radius_km[..., None, None]
    shape = np.exp(-(x_km**2 + y_km**2) / (2 * radius**2))
    return shape, x_km, y_km, radius


def sea_surface_height(eddies: Eddies, lon: np.ndarray, lat: np.ndarray, t_s: float) -> np.ndarray:
    """SSH anomaly, m, ``(S, ny, nx)``."""
    shape, *_ = _gaussians(eddies, lon, lat, t_s)
    return np.einsum("se,seyx->syx", eddies.ssh_m, shape)


def currents(eddies: Eddies, lon, lat, depth, t_s: float, config: SynthConfig) -> tuple[np.ndarray, np.ndarray]:
    """Geostrophic eddy currents plus the drift, m s-1, each ``(S, nz, ny, nx)``.

    ``u = −(g/f) ∂η/∂y``, ``v = (g/f) ∂η/∂x`` from the analytic derivatives of the Gaussians,
    times ``exp(−z/D)``; the drift is depth-independent.
    """
    shape, x_km, y_km, radius = _gaussians(eddies, lon, lat, t_s)
    amp = eddies.ssh_m[..., None, None] * shape / (radius**2 * 1000.0)  # m per m of distance per km
    deta_dx = np.einsum("seyx->syx", -amp * x_km)
    deta_dy = np.einsum("seyx->syx", -amp * y_km)
    f = 2 * OMEGA * np.sin(np.deg2rad(lat))[None, :, None]
    decay = np.exp(-np.asarray(depth) / config.velocity_decay_m)[None, :, None, None]
    u = (-GRAVITY / f * deta_dy)[:, None] * decay + eddies.drift_ms[:, 0, None, None, None]
    v = (GRAVITY / f * deta_dx)[:, None] * decay + eddies.drift_ms[:, 1, None, None, None]
    return u, v


def initial_temperature(eddies: Eddies, grid: OceanGrid, config: SynthConfig, extra: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Temperature at the first frame, °C, ``(S, nz, ny, nx)``, land NaN.

    ``T = T0(z − η·s(z)) + sst·G(z) + meridional gradient``: isotherms displaced by
    ``η = ssh·g/g' + bias`` with a vertical structure ``s(z)`` that vanishes at the surface
    and peaks in the thermocline. ``extra``: a further displacement (m) and mixed-layer
    anomaly (°C), each ``(ny, nx)``, of features only the nature run has (:func:`nature_features`).
    """
    ssh = sea_surface_height(eddies, grid.lon, grid.lat, 0.0)  # (S, ny, nx)
    z = grid.depth[None, :, None, None]
    eta = (ssh * GRAVITY / config.reduced_gravity)[:, None] + eddies.bias_m[:, None, None, None]
    if extra is not None:
        eta = eta + extra[0]
    surface = np.exp(-z / 40.0)
    structure = (1 - surface) * np.exp(-z / 1500.0)
    temp = stratification(z - eta * structure)
    temp = temp + config.sst_per_ssh * ssh[:, None] * surface
    if extra is not None:
        temp = temp + extra[1] * surface
    temp = temp - 0.25 * (grid.lat[None, None, :, None] - np.mean(config.lat_range)) * np.exp(-z / 60.0)
    return np.where(grid.mask, temp, np.nan)


def diurnal_source(grid: OceanGrid, start: pd.Timestamp, config: SynthConfig, peak_h: float = 14.0):
    """``q(t)``, °C s-1, ``(nz, 1, 1)``: diurnal heating peaking at ``peak_h`` local solar time."""
    omega = 2 * np.pi / 86400.0
    local_offset_s = np.mean(config.lon_range) / 15.0 * 3600.0
    start_s = (start - start.normalize()).total_seconds() + local_offset_s
    shape = np.exp(-grid.depth / config.diurnal_depth_m)[:, None, None]

    def source(t_s: float) -> np.ndarray:
        phase = omega * (start_s + t_s - peak_h * 3600.0)
        return -config.diurnal_amplitude * omega * np.sin(phase) * shape

    return source


def _hours(config: SynthConfig, step_h: float) -> np.ndarray:
    """Frame offsets, s, from 0 to ``config.hours`` every ``step_h`` hours."""
    return np.arange(0.0, config.hours + 1e-9, step_h) * 3600.0


def run_model(eddies: Eddies, grid: OceanGrid, config: SynthConfig, times_s: np.ndarray, start: pd.Timestamp):
    """Integrate each eddy set's temperature with its own currents; ``(T, S, nz, ny, nx)`` °C."""
    model = TracerModel(grid, kappa_h=config.kappa_h)

    def velocity(t_s: float):
        return currents(eddies, grid.lon, grid.lat, grid.depth, t_s, config)

    return model.run(initial_temperature(eddies, grid, config), times_s, velocity, diurnal_source(grid, start, config))


def _velocity_frames(eddies: Eddies, lon, lat, depth, times_s, config, mask):
    """``(T, S, nz, ny, nx)`` u and v at the frame times, land NaN."""
    frames = [currents(eddies, lon, lat, depth, t, config) for t in times_s]
    u = np.stack([f[0] for f in frames])
    v = np.stack([f[1] for f in frames])
    return np.where(mask, u, np.nan), np.where(mask, v, np.nan)


@dataclass
class SyntheticOcean:
    """The four synthetic datasets (canonical names; the synth step gives them file layouts)."""

    forecast: xr.Dataset
    currents: xr.Dataset
    truth: xr.Dataset
    ensemble: xr.Dataset
    twins: xr.Dataset | None = None  # members held out of the ensemble (SynthConfig.twins), like it ``(member, time, depth, lat, lon)``


STAGES = ("truth", "forecast", "ensemble", "currents")
CUBE = ("time", "depth", "lat", "lon")


def simulate(config: SynthConfig, on_stage: Callable[[str], None] | None = None) -> SyntheticOcean:
    """Draw the eddies and run truth, forecast and ensemble through the tracer model.

    The forecast, the ensemble and the currents depend only on the seed, not on ``config.nature``:
    the fraternal nature run draws its own features from a generator of its own
    (:data:`NATURE_STREAM`). ``on_stage(name)`` is called as each of :data:`STAGES` is finished (for progress bars).
    """
    rng, start, grid, truth_eddies = _setting(config)
    forecast_eddies = perturb(truth_eddies, 1, config, rng)
    member_eddies = perturb(forecast_eddies, config.members, config, rng)
    notify = on_stage or (lambda stage: None)
    six_hourly = _hours(config, config.truth_step_h)
    if config.nature == "fraternal":
        truth = nature_run(truth_eddies, grid, config, six_hourly, start)
    else:
        truth = _gridded(truth_eddies, grid, config, six_hourly, start).isel(set=0, drop=True)
    notify("truth")
    twelve_hourly = _hours(config, config.forecast_step_h)
    forecast = _gridded(forecast_eddies, grid, config, twelve_hourly, start, with_currents=False).isel(set=0, drop=True)
    notify("forecast")
    ensemble = _gridded(member_eddies, grid, config, six_hourly, start).rename(set="member")
    notify("ensemble")
    twins = None
    if config.twins:
        twin_eddies = perturb(forecast_eddies, config.twins, config, np.random.default_rng([config.seed, TWIN_STREAM]))
        twins = _gridded(twin_eddies, grid, config, six_hourly, start).rename(set="member")
    flow = _currents_product(forecast_eddies, grid.depth, config, start)
    notify("currents")
    return SyntheticOcean(forecast=forecast, currents=flow, truth=truth, ensemble=ensemble, twins=twins)


def _setting(config: SynthConfig) -> tuple[np.random.Generator, pd.Timestamp, OceanGrid, Eddies]:
    """The forecast system's generator (after the truth's eddies), the first frame, the grid and the truth's eddies."""
    rng = np.random.default_rng(config.seed)
    start = pd.Timestamp(config.start)
    lon, lat = grid_axes(config.lon_range, config.lat_range, config.resolution)
    grid = make_grid(lon, lat, layer_depths(config.layers))
    return rng, start, grid, draw_truth_eddies(config, rng)


def identical_truth(config: SynthConfig) -> xr.Dataset:
    """The identical world's truth of ``config``'s seed, ``(time, depth, lat, lon)``: what :func:`simulate` gives with
    ``nature="identical"``, without the forecast and the ensemble (whose files both natures share)."""
    _, start, grid, eddies = _setting(config)
    return _gridded(eddies, grid, config, _hours(config, config.truth_step_h), start).isel(set=0, drop=True)


def _stamps(start: pd.Timestamp, seconds: np.ndarray) -> np.ndarray:
    return (start + pd.to_timedelta(seconds, unit="s")).to_numpy()


def _gridded(eddies: Eddies, grid: OceanGrid, config: SynthConfig, times_s, start, with_currents: bool = True) -> xr.Dataset:
    """Temperature (and currents) of every eddy set at ``times_s``: ``(set, time, depth, lat, lon)``."""
    dims = ("set",) + CUBE
    data = {"temp": (dims, np.moveaxis(run_model(eddies, grid, config, times_s, start), 1, 0))}
    if with_currents:
        u, v = _velocity_frames(eddies, grid.lon, grid.lat, grid.depth, times_s, config, grid.mask)
        data.update(u=(dims, np.moveaxis(u, 1, 0)), v=(dims, np.moveaxis(v, 1, 0)))
    coords = {"set": np.arange(eddies.lon.shape[0]), "time": _stamps(start, times_s), "depth": grid.depth, "lat": grid.lat, "lon": grid.lon}
    return xr.Dataset(data, coords=coords)


def _currents_product(eddies: Eddies, depth: np.ndarray, config: SynthConfig, start: pd.Timestamp) -> xr.Dataset:
    """The forecast system's currents as a separate product: 1/10°, daily, on a 0.5° wider region."""
    daily = _hours(config, config.currents_step_h)
    widen = lambda bounds: (bounds[0] - 0.5, bounds[1] + 0.5)  # noqa: E731
    lon, lat = grid_axes(widen(config.lon_range), widen(config.lat_range), config.currents_resolution)
    mask = make_grid(lon, lat, depth).mask
    u, v = _velocity_frames(eddies, lon, lat, depth, daily, config, mask)
    return xr.Dataset(
        {"u": (CUBE, u[:, 0]), "v": (CUBE, v[:, 0])},
        coords={"time": _stamps(start, daily), "depth": depth, "lat": lat, "lon": lon},
    )


TWIN_STREAM = 2  # the held-out twins' generator: default_rng([seed, TWIN_STREAM])
NATURE_STREAM = 1  # the fraternal nature's generator: default_rng([seed, NATURE_STREAM]), apart from the forecast system's draws


def nature_run(eddies: Eddies, grid: OceanGrid, config: SynthConfig, times_s: np.ndarray, start: pd.Timestamp) -> xr.Dataset:
    """The fraternal truth: ``temp``, ``u``, ``v`` ``(time, depth, lat, lon)`` on ``grid``.

    The truth's mesoscale ``eddies`` plus :func:`nature_features`, integrated with the nature's
    own diffusivity, mixed-layer current and diurnal cycle on a grid ``refinement`` times finer
    (each output cell split into ``r × r`` cells of the same water mask), then averaged back.
    """
    nature = config.fraternal
    rng = np.random.default_rng([config.seed, NATURE_STREAM])
    fine = refined(grid, nature.refinement)
    everything = eddies.joined(small_eddies(config, rng))
    extra = nature_features(fine, config, rng)
    angle = rng.uniform(0.0, 2 * np.pi)
    surface = nature.mixed_layer_current * np.exp(-fine.depth / nature.mixed_layer_depth_m)[None, :, None, None]
    wind = (surface * np.cos(angle), surface * np.sin(angle))
    physics = replace(config, kappa_h=nature.kappa_h, diurnal_amplitude=nature.diurnal_amplitude, diurnal_depth_m=nature.diurnal_depth_m)

    def velocity(t_s: float):
        u, v = currents(everything, fine.lon, fine.lat, fine.depth, t_s, config)
        return u + wind[0], v + wind[1]

    model = TracerModel(fine, kappa_h=nature.kappa_h)
    temp = model.run(initial_temperature(everything, fine, physics, extra), times_s, velocity,
                     diurnal_source(fine, start, physics, nature.diurnal_peak_h))[:, 0]
    flow = [velocity(t) for t in times_s]
    u = np.where(fine.mask, np.stack([f[0][0] for f in flow]), np.nan)
    v = np.where(fine.mask, np.stack([f[1][0] for f in flow]), np.nan)
    coarse = {name: (CUBE, block_mean(values, nature.refinement)) for name, values in (("temp", temp), ("u", u), ("v", v))}
    coords = {"time": _stamps(start, times_s), "depth": grid.depth, "lat": grid.lat, "lon": grid.lon}
    return xr.Dataset(coarse, coords=coords).where(xr.DataArray(grid.mask, dims=CUBE[1:]))


def refined(grid: OceanGrid, r: int) -> OceanGrid:
    """``grid`` with each cell split into ``r × r`` cells of its water mask (cell centres ``r`` times closer)."""
    def split(axis: np.ndarray) -> np.ndarray:
        step = float(np.diff(axis).mean()) if axis.size > 1 else 1.0
        return (axis[:, None] + (np.arange(r) - (r - 1) / 2)[None, :] * step / r).ravel()

    mask = np.repeat(np.repeat(grid.mask, r, axis=1), r, axis=2)
    return OceanGrid(lon=split(grid.lon), lat=split(grid.lat), depth=grid.depth, mask=mask)


def block_mean(values: np.ndarray, r: int) -> np.ndarray:
    """``(..., ny·r, nx·r)`` → ``(..., ny, nx)``: the mean of each ``r × r`` block (NaN where all are NaN)."""
    *lead, ny, nx = values.shape
    blocks = values.reshape(*lead, ny // r, r, nx // r, r)
    with np.errstate(invalid="ignore"):
        count = np.isfinite(blocks).sum(axis=(-3, -1))
        total = np.nansum(blocks, axis=(-3, -1))
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def small_eddies(config: SynthConfig, rng: np.random.Generator) -> Eddies:
    """The nature's sub-mesoscale eddies of one set: uniform centres in the region, random sign (drift and bias: see
    :meth:`Eddies.joined`)."""
    nature, n = config.fraternal, config.fraternal.small_eddies
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    return Eddies(
        lon=rng.uniform(*config.lon_range, n)[None], lat=rng.uniform(*config.lat_range, n)[None],
        radius_km=rng.uniform(*nature.small_radius_km, n)[None], ssh_m=(sign * rng.uniform(*nature.small_ssh_m, n))[None],
        drift_ms=np.zeros((1, 2)), bias_m=np.zeros(1),
    )


def nature_features(grid: OceanGrid, config: SynthConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Thermocline displacement (m) and mixed-layer anomaly (°C), each ``(ny, nx)``: a meandering upwelling filament
    with its two fronts, plus unresolved variability.

    The filament crosses the region through a random point at a random angle; its axis meanders
    by a sine of 60–120 km wavelength and 10–25 km amplitude; cold (raised isotherms) or warm at
    random. The variability is white noise smoothed by a Gaussian of ``unresolved_scale_km`` and
    scaled to the given std. A localised feature, not a step across the region: a large-scale
    shift of the thermocline is what the members' own bias perturbations span already.
    """
    from scipy import ndimage

    nature = config.fraternal
    lat0 = np.mean(config.lat_range)
    x = (grid.lon[None, :] - rng.uniform(*config.lon_range)) * KM_PER_DEG * np.cos(np.deg2rad(lat0))
    y = (grid.lat[:, None] - rng.uniform(*config.lat_range)) * KM_PER_DEG
    angle, wavelength, amplitude = rng.uniform(0, np.pi), rng.uniform(60.0, 120.0), rng.uniform(10.0, 25.0)
    along, across = x * np.cos(angle) + y * np.sin(angle), -x * np.sin(angle) + y * np.cos(angle)
    sign = -1.0 if rng.random() < 0.5 else 1.0
    side = sign / np.cosh((across - amplitude * np.sin(2 * np.pi * along / wavelength)) / nature.upwelling_width_km) ** 2
    cell_km = float(np.diff(grid.lat).mean()) * KM_PER_DEG
    noise = rng.standard_normal((2, grid.lat.size, grid.lon.size))
    smooth = ndimage.gaussian_filter(noise, (0, nature.unresolved_scale_km / cell_km, nature.unresolved_scale_km / cell_km), mode="wrap")
    smooth /= smooth.std(axis=(1, 2), keepdims=True)
    displacement = nature.upwelling_displacement_m * side + nature.unresolved_displacement_m * smooth[0]
    anomaly = nature.upwelling_sst * side + nature.unresolved_sst * smooth[1]
    return displacement, anomaly


def forecast_rmse(ocean: SyntheticOcean) -> float:
    """Layer-mean RMSE of the forecast against the truth, °C, averaged over the truth's frames.

    The forecast is interpolated linearly in time to the 6-hourly truth frames; the RMSE over the
    water of each layer and frame is averaged over layers, then over frames (the paper's score).
    """
    forecast = ocean.forecast.temp.interp(time=ocean.truth.time)
    squared = (forecast - ocean.truth.temp) ** 2
    return float(np.sqrt(squared.mean(("lat", "lon"), skipna=True)).mean(("depth", "time")))
