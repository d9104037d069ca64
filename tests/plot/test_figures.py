"""auvplan.plot.figures: each figure writes a PNG from small inputs and draws what it says (Agg, headless).

The figure is kept (``figures._save`` wrapped) so its axes, lines, bars and patches can be checked.
"""

import matplotlib
import matplotlib.image
import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import PolyCollection
from matplotlib.container import ErrorbarContainer
from matplotlib.patches import Circle, Rectangle
from scipy import stats

from auvplan.plot import figures
from auvplan.steps.cycle import CycleRow
from tests.env.conftest import N_LAT, N_LAYER, N_LON, make_field

SCENARIO = {"obstacles": {
    "spheres": [{"centre": [112.5, 18.0, 5], "radius_km": 8.0}],
    "cuboids": [{"lon": [113.0, 113.3], "lat": [17.5, 17.7], "layers": [1, 4]}],
    "dynamic": [{"lon": [114.0, 114.2], "lat": [18.2, 18.4], "layers": [1, 10], "velocity_kmh": [-0.5, 0.2]}],
}}


@pytest.fixture
def drawn(monkeypatch) -> list:
    """The figures drawn during the test, in order."""
    kept, save = [], figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, path: kept.append(fig) or save(fig, path))
    return kept


def assert_png(path, returned) -> None:
    assert returned == path and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width = matplotlib.image.imread(path).shape[:2]
    assert height > 100 and width > 100


def tracks(n_auv: int, n_step: int = 5, lon0: float = 112.5) -> xr.Dataset:
    """A paths dataset: AUV ``a`` heads east along lat 17.5 + 0.3 a, diving 10 m a step."""
    shape, step = (n_auv, n_step), np.arange(n_step)
    lon = np.broadcast_to(lon0 + 0.1 * step, shape)
    lat = np.broadcast_to(17.5 + 0.3 * np.arange(n_auv)[:, None], shape)
    dims = ("trajectory", "obs")
    return xr.Dataset({"lon": (dims, lon), "lat": (dims, lat), "depth": (dims, np.broadcast_to(10.0 * step, shape))})


def test_reward_curves_smooth_each_planner_and_band_the_seeds(tmp_path, drawn):
    rng = np.random.default_rng(0)
    runs = [rng.normal(size=30), rng.normal(size=25)]
    path = tmp_path / "rewards.png"
    assert_png(path, figures.reward_curves({"GE-D3QN": runs, "random": [np.arange(6.0)]}, path, window=10))
    (ax,) = drawn[0].axes
    ge, rand = ax.get_lines()
    assert ge.get_label() == "GE-D3QN (2 seeds)" and rand.get_label() == "random (1 seed)"
    smooth = [np.convolve(r[:25], np.ones(10) / 10, mode="valid") for r in runs]  # the common 25 episodes
    np.testing.assert_allclose(ge.get_xdata(), np.arange(10, 26))
    np.testing.assert_allclose(ge.get_ydata(), np.mean(smooth, axis=0))
    np.testing.assert_allclose(rand.get_xdata(), np.arange(1, 7))  # shorter than the window: unsmoothed
    np.testing.assert_allclose(rand.get_ydata(), np.arange(6.0))
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 1  # a band only where there are several seeds
    assert matplotlib.colors.to_hex(ge.get_color()) == figures.planner_colour("GE-D3QN")


def test_paths_plan_draws_one_panel_per_planner_with_its_tracks_and_obstacles(tmp_path, drawn):
    mask = np.ones((N_LAYER, N_LAT, N_LON), bool)
    mask[:, 15:, :5] = False  # land in the north-west
    field = make_field(mask=mask)
    path = tmp_path / "plan.png"
    assert_png(path, figures.paths_plan(field, {"greedy": tracks(2), "random": tracks(3)}, SCENARIO, path, layer=3))
    *panels, colourbar = drawn[0].axes
    assert [ax.get_title() for ax in panels] == ["greedy", "random"]
    assert [len(ax.get_lines()) for ax in panels] == [4 * 2, 4 * 3]  # track (outline and line), samples and start of each AUV
    np.testing.assert_allclose(panels[1].get_lines()[4].get_ydata(), 17.8)  # the second AUV's track
    patches = [type(p) for p in panels[0].patches]
    assert patches.count(Circle) == 1 and patches.count(Rectangle) == 2
    assert panels[0].get_xlim() == (112.0, float(field.lon[-1])) and colourbar.get_ylabel() == "mean RankGauss |ΔT| at 30 m"


def test_paths_plan_shows_the_layer_the_auvs_sample_with_its_land_and_the_region(tmp_path, drawn):
    mask = np.ones((N_LAYER, N_LAT, N_LON), bool)
    mask[4, :, :3] = False  # seabed in the west at the layer the tracks sample most
    field = make_field(mask=mask)
    deep = tracks(2).assign(depth=lambda ds: ds.depth * 0 + float(field.depth[4]))
    path = tmp_path / "plan.png"
    scenario = {"region": {"lon": [112.4, 113.0], "lat": None}}
    assert_png(path, figures.paths_plan(field, {"greedy": deep}, scenario, path))
    panel, colourbar = drawn[0].axes
    assert colourbar.get_ylabel() == f"mean RankGauss |ΔT| at {float(field.depth[4]):.0f} m"
    land = panel.collections[1].get_array()  # the background, then land and seabed at that layer (whole cells)
    assert int(np.ma.count(land)) == 3 * N_LAT
    (region,) = [p for p in panel.patches if isinstance(p, Rectangle)]
    assert region.get_x() == 112.4 and region.get_width() == pytest.approx(0.6)
    assert region.get_height() == pytest.approx(float(field.lat[-1] - field.lat[0]))  # no lat bounds: the field's extent


def test_paths_3d_draws_depth_downwards(tmp_path, drawn):
    path = tmp_path / "3d.png"
    assert_png(path, figures.paths_3d({"GE-D3QN": tracks(2), "lawnmower": tracks(1)}, path))
    axes = drawn[0].axes
    assert [ax.name for ax in axes] == ["3d", "3d"] and [len(ax.get_lines()) for ax in axes] == [2, 1]
    lon, lat, z = axes[0].get_lines()[1].get_data_3d()
    np.testing.assert_allclose(z, [0, -10, -20, -30, -40])
    np.testing.assert_allclose(lat, 17.8)


def test_rmse_bars_are_the_means_with_their_intervals_and_the_paper_marker(tmp_path, drawn):
    groups = {"GE-D3QN": [0.50, 0.52, 0.51], "random (3 AUVs)": [0.60]}
    path = tmp_path / "rmse.png"
    assert_png(path, figures.rmse_bars(groups, path, "RMSE", reference={"GE-D3QN": 0.5324}))
    (ax,) = drawn[0].axes
    np.testing.assert_allclose([bar.get_height() for bar in ax.patches], [0.51, 0.60])
    assert matplotlib.colors.to_hex(ax.patches[1].get_facecolor()) == figures.planner_colour("random")  # colour by the first word
    half = stats.t.ppf(0.975, 2) * np.std(groups["GE-D3QN"], ddof=1) / np.sqrt(3)  # 95 % Student t, 3 seeds
    (errorbar,) = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    (bars,) = errorbar.lines[2]  # (data line, caps, bar lines)
    segments = bars.get_segments()
    np.testing.assert_allclose(segments[0][:, 1], [0.51 - half, 0.51 + half])
    np.testing.assert_allclose(segments[1][:, 1], [0.60, 0.60])  # one seed: no interval
    (paper,) = [line for line in ax.get_lines() if line.get_label() == "paper"]
    assert list(paper.get_xdata()) == [0] and list(paper.get_ydata()) == [0.5324]
    assert [t.get_text() for t in ax.get_xticklabels()] == list(groups) and ax.get_ylim()[0] == pytest.approx((0.51 - half) * 0.9)


def test_field_panels_show_four_fields_of_one_frame_and_the_deepest_layer_at_most(tmp_path, drawn):
    field = make_field()
    field["dtemp"].values[9, N_LAYER - 1] = np.linspace(-0.3, 0.2, N_LAT * N_LON).reshape(N_LAT, N_LON)  # frame 10's ΔT, bottom layer
    path = tmp_path / "field.png"
    assert_png(path, figures.field_panels(field, path, frame=10, layer=99))
    fig = drawn[0]
    assert len(fig.axes) == 8  # four panels, each with its colour bar
    titles = [ax.get_title() for ax in fig.axes[:4]]
    assert titles == ["temperature (°C)", "RankGauss temperature", "ΔT over 6 h (°C)", "RankGauss |ΔT|"]
    assert fig.get_suptitle() == f"field.nc at 2021-07-03 12:00, {(N_LAYER - 1) * 10} m"
    mesh = fig.axes[2].collections[0]
    assert mesh.get_clim() == (-0.3, 0.3)  # ΔT is symmetric about zero
    np.testing.assert_allclose([mesh.get_array().min(), mesh.get_array().max()], [-0.3, 0.2])


def test_field_panels_of_a_short_field_draw_its_last_frame(tmp_path, drawn):
    short = make_field().isel(time=slice(0, 5), gtime=slice(0, 4))  # a valid field.nc of 5 frames
    figures.field_panels(short, tmp_path / "field.png")
    assert drawn[0].get_suptitle().startswith("field.nc at 2021-07-02 00:00")


def test_field_panels_never_draw_a_later_frames_gradient(tmp_path, drawn):
    field = make_field()
    field["dtemp"].values[:] = np.arange(field.sizes["gtime"], dtype=float)[:, None, None, None]  # ΔT value = its gtime index
    figures.field_panels(field, tmp_path / "field.png", frame=0)
    shown = drawn[0].axes[2].collections[0].get_array()
    assert not np.any(shown == field.sizes["gtime"] - 1)


def test_cycle_rmse_draws_forecast_and_analysis_except_without_observations(tmp_path, drawn):
    rows = [CycleRow(k, "no observations", 1.0 + k, 1.0 + k) for k in range(3)]
    rows += [CycleRow(k, "GE-D3QN", 0.9 - 0.1 * k, 0.6 - 0.1 * k) for k in range(3)]
    path = tmp_path / "cycles.png"
    assert_png(path, figures.cycle_rmse(rows, path))
    (ax,) = drawn[0].axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert set(lines) == {"no observations", "GE-D3QN: analysis", "GE-D3QN: forecast"}
    np.testing.assert_allclose(lines["GE-D3QN: forecast"].get_ydata(), [0.9, 0.8, 0.7])
    np.testing.assert_allclose(lines["GE-D3QN: analysis"].get_xdata(), [0, 1, 2])  # windows numbered as in cycles.csv
    assert list(ax.get_xticks()) == [0, 1, 2]
    assert not ax.collections  # one seed: no confidence band


def test_cycle_rmse_bands_the_seeds(tmp_path, drawn):
    rows = [CycleRow(k, "info-greedy", 0.9, 0.6 + 0.01 * seed, seed=seed) for k in range(2) for seed in range(3)]
    figures.cycle_rmse(rows, tmp_path / "cycles.png")
    (ax,) = drawn[0].axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_allclose(lines["info-greedy: analysis"].get_ydata(), [0.61, 0.61])  # the mean over seeds
    assert len(ax.collections) == 1  # the 95 % CI as a band


def test_figures_run_headless():
    assert matplotlib.get_backend().lower() == "agg"


def test_increment_map_draws_the_frame_and_layer_with_most_observations(tmp_path, drawn):
    times = np.datetime64("2024-01-01T00") + np.arange(3) * np.timedelta64(6, "h")
    depth, lat, lon = np.array([0.0, 50.0]), np.arange(5.0), np.arange(6.0)
    prior = np.zeros((3, 2, 5, 6))
    mean = prior.copy()
    mean[1, 1, 2, 3] = 0.4  # the increment at frame 1, 50 m
    cube = ("time", "depth", "lat", "lon")
    analysis = xr.Dataset({"temp_mean": (cube, mean), "temp_prior_mean": (cube, prior), "temp_spread": (cube, np.ones_like(prior)),
                           "obs_time": ("obs", times[[1, 1, 1, 2]]), "obs_depth": ("obs", [50.0, 48.0, 60.0, 0.0]),
                           "obs_lon": ("obs", [3.0, 3.1, 2.9, 1.0]), "obs_lat": ("obs", [2.0, 2.0, 2.1, 1.0])},
                          coords={"time": times, "depth": depth, "lat": lat, "lon": lon})
    assert_png(tmp_path / "increment.png", figures.increment_map(analysis, tmp_path / "increment.png"))
    fig = drawn[-1]
    assert "06:00, 50 m (4 observations)" in fig._suptitle.get_text()
    increment = fig.axes[0].collections[0].get_array()
    assert float(np.max(increment)) == pytest.approx(0.4)
