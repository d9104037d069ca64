"""The report's figures: reward curves, AUV paths (plan view and 3-D), RMSE bars, the field.

Each function draws one PNG and returns its path; matplotlib runs headless (Agg).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from auvplan.agents.cores import CORES  # noqa: E402
from auvplan.geo import KM_PER_DEG  # noqa: E402
from auvplan.stats import mean_ci  # noqa: E402

LAND = ListedColormap(["#c8b88a"])
BASELINE_COLOURS = {"greedy": "#ff7f0e", "lawnmower": "#8c564b", "random": "#7f7f7f"}


def planner_colour(label: str, default: str | None = None) -> str | None:
    """A planner's figure colour: learned agents from the core table, then the baselines."""
    agents = {core.paper_name: core.colour for core in CORES.values()}
    return agents.get(label) or BASELINE_COLOURS.get(label, default)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=120, bbox_inches="tight", format="png")  # PNG also when written to a temporary name
    plt.close(fig)
    return path


def reward_curves(curves: dict[str, list[np.ndarray]], path: Path, window: int = 10, title: str = "") -> Path:
    """Fleet reward per episode, smoothed by a moving mean; the band spans min–max over seeds."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, runs in sorted(curves.items()):
        length = min(len(r) for r in runs)
        stack = np.stack([np.convolve(r[:length], np.ones(window) / window, mode="valid") if length >= window else r[:length] for r in runs])
        episodes = np.arange(stack.shape[1]) + (window if length >= window else 1)
        colour = planner_colour(label)
        ax.plot(episodes, stack.mean(axis=0), color=colour, label=f"{label} ({len(runs)} seed{'s' * (len(runs) > 1)})")
        if len(runs) > 1:
            ax.fill_between(episodes, stack.min(axis=0), stack.max(axis=0), color=colour, alpha=0.2, linewidth=0)
    ax.set(xlabel="episode", ylabel=f"fleet reward ({window}-episode mean)", title=title or "Training reward")
    ax.grid(alpha=0.3)
    ax.legend(frameon=False)
    return _save(fig, path)


def _obstacle_patches(ax, scenario: dict) -> None:
    obstacles = scenario.get("obstacles", {})
    for sphere in obstacles.get("spheres", []):
        lon, lat, _ = sphere["centre"]
        radius_deg = sphere["radius_km"] / KM_PER_DEG
        ax.add_patch(Circle((lon, lat), radius_deg, fill=False, edgecolor="black", linewidth=1.2))
    for box in obstacles.get("cuboids", []):
        ax.add_patch(Rectangle((box["lon"][0], box["lat"][0]), np.ptp(box["lon"]), np.ptp(box["lat"]), fill=False, edgecolor="black", linewidth=1.2))
    for box in obstacles.get("dynamic", []):
        ax.add_patch(
            Rectangle(
                (box["lon"][0], box["lat"][0]), np.ptp(box["lon"]), np.ptp(box["lat"]), fill=False, edgecolor="black", linestyle="--", linewidth=1.2
            )
        )
        ve, vn = box["velocity_kmh"]
        hours = 120.0
        ax.annotate("", xy=(box["lon"][0] + ve * hours / KM_PER_DEG, box["lat"][0] + vn * hours / KM_PER_DEG), xytext=(box["lon"][0], box["lat"][0]),
                    arrowprops={"arrowstyle": "->", "linestyle": "--", "color": "black"})


def paths_plan(field: xr.Dataset, paths: dict[str, xr.Dataset], scenario: dict, path: Path, layer: int | None = None) -> Path:
    """Plan view: each planner's AUV tracks over the mean RankGauss gradient of one layer, with land and seabed there.

    Parameters
    ----------
    field
        field.nc: ``dtemp_rg`` ``(gtime, depth, lat, lon)`` and ``mask`` ``(depth, lat, lon)``.
    paths
        Label → paths dataset with ``lon``, ``lat`` (degrees) and ``depth`` (m) of ``(trajectory, obs)``.
    scenario
        The scenario as plain data (a paths file's ``scenario_json``): its obstacles and its ``region``
        box (dashed) are drawn.
    path
        The PNG to write.
    layer
        0-based layer of the background, clamped to the field's; default: the layer nearest the
        median depth of every sample, where the AUVs mostly are.
    """
    n = len(paths)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.2), squeeze=False, sharey=True)
    if layer is None:
        depths = np.concatenate([np.ravel(ds.depth.values) for ds in paths.values()])
        depths = depths[np.isfinite(depths)]
        layer = int(np.argmin(np.abs(field.depth.values - np.median(depths)))) if depths.size else 0
    layer = min(layer, field.sizes["depth"] - 1)
    background = field.dtemp_rg.isel(depth=layer).mean("gtime")
    land = field["mask"].isel(depth=layer) == 0  # land and seabed at the layer drawn
    region = scenario.get("region") or {}
    for ax, (label, ds) in zip(axes[0], paths.items()):
        mesh = ax.pcolormesh(field.lon, field.lat, background, cmap="viridis", shading="auto", vmin=-3, vmax=3)
        if land.any():
            ax.pcolormesh(field.lon, field.lat, land.where(land), cmap=LAND, shading="auto")  # whole cells, as the AUVs see them
        if region.get("lon") is not None or region.get("lat") is not None:
            lon = region.get("lon") or (float(field.lon[0]), float(field.lon[-1]))
            lat = region.get("lat") or (float(field.lat[0]), float(field.lat[-1]))
            ax.add_patch(Rectangle((lon[0], lat[0]), np.ptp(lon), np.ptp(lat), fill=False, edgecolor="0.3", linestyle=":", linewidth=1.2))
        for auv in range(ds.sizes["trajectory"]):
            ax.plot(ds.lon[auv], ds.lat[auv], "-", color="black", linewidth=2.8)  # an outline: the track shows on pale cells too
            ax.plot(ds.lon[auv], ds.lat[auv], "-", color="white", linewidth=1.6)
            ax.plot(ds.lon[auv], ds.lat[auv], ".", color="black", markersize=3)
            ax.plot(ds.lon[auv, 0], ds.lat[auv, 0], "o", color="white", markeredgecolor="black", markersize=6)
        _obstacle_patches(ax, scenario)
        ax.set(
            title=label, xlabel="longitude (°E)", xlim=(float(field.lon[0]), float(field.lon[-1])), ylim=(float(field.lat[0]), float(field.lat[-1]))
        )
        ax.set_aspect(1 / np.cos(np.deg2rad(float(field.lat.mean()))))  # a degree of longitude is shorter than one of latitude
    axes[0, 0].set_ylabel("latitude (°N)")
    fig.colorbar(mesh, ax=axes[0].tolist(), shrink=0.8, label=f"mean RankGauss |ΔT| at {float(field.depth[layer]):.0f} m")
    return _save(fig, path)


def paths_3d(paths: dict[str, xr.Dataset], path: Path) -> Path:
    """3-D tracks (depth down) of each planner, one panel per planner."""
    n = len(paths)
    fig = plt.figure(figsize=(4.5 * n, 4.5))
    for i, (label, ds) in enumerate(paths.items()):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        for auv in range(ds.sizes["trajectory"]):
            ax.plot(ds.lon[auv], ds.lat[auv], -ds.depth[auv], "-o", markersize=2, linewidth=1.2)
        ax.set(title=label, xlabel="lon (°E)", ylabel="lat (°N)", zlabel="−depth (m)")
    return _save(fig, path)


def rmse_bars(groups: dict[str, list[float]], path: Path, title: str, reference: dict[str, float] | None = None) -> Path:
    """Mean RMSE per group with a 95 % confidence interval over seeds; the paper's value as a marker."""

    labels = list(groups)
    means, halves = zip(*(mean_ci(groups[label]) for label in labels))
    fig, ax = plt.subplots(figsize=(1.3 * len(labels) + 2, 4))
    x = np.arange(len(labels))
    ax.bar(x, means, yerr=np.nan_to_num(halves), capsize=4, color=[planner_colour(label.split(" ")[0], "#4c72b0") for label in labels])
    if reference:
        ax.plot([i for i, label in enumerate(labels) if label in reference], [reference[label] for label in labels if label in reference],
                "k_", markersize=22, markeredgewidth=2, label="paper")
        ax.legend(frameon=False)
    ax.set_xticks(x, labels, rotation=20)
    low = min(m - (h if np.isfinite(h) else 0) for m, h in zip(means, halves))
    ax.set(ylabel="analysis RMSE (°C)", title=title, ylim=(max(0.0, low * 0.9), None))
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def field_panels(field: xr.Dataset, path: Path, frame: int = 10, layer: int = 0) -> Path:
    """Fig. 3: temperature, its RankGauss, the time gradient and its RankGauss, one frame and layer.

    ``frame`` and ``layer`` are clamped to the field: frame 0 has no gradient, so frames start at 1.
    """
    layer = min(layer, field.sizes["depth"] - 1)
    frame = min(max(frame, 1), field.sizes["time"] - 1)
    panels = [
        (field.temp.isel(time=frame, depth=layer), "temperature (°C)", "RdYlBu_r"),
        (field.temp_rg.isel(time=frame, depth=layer), "RankGauss temperature", "RdYlBu_r"),
        (field.dtemp.isel(gtime=frame - 1, depth=layer), "ΔT over 6 h (°C)", "RdBu_r"),
        (field.dtemp_rg.isel(gtime=frame - 1, depth=layer), "RankGauss |ΔT|", "viridis"),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4), sharey=True)
    for ax, (values, label, cmap) in zip(axes, panels):
        limit = float(np.nanmax(np.abs(values))) if "ΔT over" in label else None
        mesh = ax.pcolormesh(field.lon, field.lat, values, cmap=cmap, shading="auto", vmin=-limit if limit else None, vmax=limit)
        ax.set(title=label, xlabel="longitude (°E)")
        ax.set_aspect("equal")
        fig.colorbar(mesh, ax=ax, shrink=0.75)
    axes[0].set_ylabel("latitude (°N)")
    when = str(field.time.values[frame])[:16].replace("T", " ")
    fig.suptitle(f"field.nc at {when}, {float(field.depth[layer]):.0f} m")
    return _save(fig, path)


def increment_map(analysis: xr.Dataset, path: Path) -> Path:
    """The analysis increment (analysis mean − prior mean, °C) at the layer and frame with the most observations, with
    those observations; beside it the analysis spread at the same layer and frame."""
    frames = np.abs(analysis.time.values[:, None] - analysis.obs_time.values[None, :]).argmin(axis=0)
    layers = np.abs(analysis.depth.values[:, None] - analysis.obs_depth.values[None, :]).argmin(axis=0)
    frame, layer = int(np.bincount(frames).argmax()), int(np.bincount(layers).argmax())
    increment = (analysis.temp_mean - analysis.temp_prior_mean).isel(time=frame, depth=layer)
    limit = float(np.nanmax(np.abs(increment))) or 1e-3
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    panels = ((increment, "analysis − prior mean (°C)", "RdBu_r", -limit, limit),
              (analysis.temp_spread.isel(time=frame, depth=layer), "analysis spread (°C)", "viridis", None, None))
    for ax, (values, label, cmap, low, high) in zip(axes, panels):
        mesh = ax.pcolormesh(analysis.lon, analysis.lat, values, cmap=cmap, shading="auto", vmin=low, vmax=high)
        ax.scatter(analysis.obs_lon, analysis.obs_lat, s=8, c="k", marker=".", label="observations (all frames, depths)")
        ax.set(title=label, xlabel="longitude (°E)")
        ax.set_aspect("equal")
        fig.colorbar(mesh, ax=ax, shrink=0.75)
    axes[0].set_ylabel("latitude (°N)")
    axes[0].legend(loc="lower left", fontsize=7)
    when = str(analysis.time.values[frame])[:16].replace("T", " ")
    fig.suptitle(f"analysis increment at {when}, {float(analysis.depth[layer]):.0f} m ({analysis.sizes['obs']} observations)")
    return _save(fig, path)


def cycle_rmse(rows, path: Path) -> Path:
    """Analysis RMSE per window and strategy: the mean over seeds with its 95 % CI as a band (rows of several
    seeds), the forecast's mean dashed; the ensemble without observations in grey."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for strategy in dict.fromkeys(r.strategy for r in rows):
        mine = [r for r in rows if r.strategy == strategy]
        windows = sorted({r.cycle for r in mine})
        colour = planner_colour(strategy, "#333333" if strategy == "no observations" else "#d62728")
        analysis = np.array([mean_ci([r.rmse_analysis for r in mine if r.cycle == k]) for k in windows])
        x = np.array(windows)  # numbered as in cycles.csv and the tables: window 0 first
        ax.plot(x, analysis[:, 0], "-o", color=colour, label=strategy if strategy == "no observations" else f"{strategy}: analysis")
        if np.isfinite(analysis[:, 1]).any():
            ax.fill_between(x, analysis[:, 0] - analysis[:, 1], analysis[:, 0] + analysis[:, 1], color=colour, alpha=0.15, linewidth=0)
        if strategy != "no observations":
            forecast = [np.mean([r.rmse_forecast for r in mine if r.cycle == k]) for k in windows]
            ax.plot(x, forecast, "--", color=colour, alpha=0.6, linewidth=1, label=f"{strategy}: forecast")
    ax.set(xlabel="window (120 h)", ylabel="RMSE against the truth (°C)",
           title="Observe–assimilate cycle (dashed: each window's forecast; bands: 95 % CI over seeds)")
    ax.title.set_fontsize(9)
    ax.set_xticks(sorted({r.cycle for r in rows}))
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=7)
    return _save(fig, path)
