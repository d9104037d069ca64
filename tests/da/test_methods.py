"""The filter table: names, parameters and their problems, unknown names refused, a new filter registered."""

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.da.methods import FILTERS, Filter, Letkf, LocalParticleFilter, ParticleFilter, make_filter, name_of
from auvplan.da.observe import Sensor
from auvplan.da.window import Observations, Settings, run_window
from auvplan.errors import ConfigError


def tiny_prior(members=4, frames=3):
    """Random members on 2 layers × 5 × 6 cells (one land cell), 6 h apart, no currents."""
    rng = np.random.default_rng(0)
    temp = 20 + rng.normal(size=(members, frames, 2, 5, 6))
    temp[:, :, 1, 0, 0] = np.nan
    coords = {"member": np.arange(members), "time": pd.date_range("2021-07-01", periods=frames, freq="6h"),
              "depth": [0.0, 10.0], "lat": np.linspace(15, 15.4, 5), "lon": np.linspace(112, 112.5, 6)}
    return xr.Dataset({"temp": (("member", "time", "depth", "lat", "lon"), temp)}, coords=coords)


def two_samples(prior):
    times = prior.time.values[[0, 2]]
    return Observations(times, np.array([0.0, 5.0]), np.array([15.2, 15.1]), np.array([112.2, 112.3]), np.array([21.0, 19.0]))


def test_make_filter_takes_the_options_each_filter_has_and_refuses_the_others():
    local = {"obs_error": 0.3, "localization_km": 20.0, "localization_m": 50.0}
    assert make_filter("lpf", **local, jitter=0.2) == LocalParticleFilter(0.3, 20.0, 50.0, 0.2)
    assert make_filter("letkf", **local, inflation=1.1) == Letkf(0.3, 20.0, 50.0, 1.1)
    assert make_filter("pf", obs_error=0.3, jitter=0.2, resampling="residual") == ParticleFilter(0.3, 0.2, "residual")
    with pytest.raises(ConfigError, match=r"^method: inflation: not a parameter of filter 'lpf' \(its parameters: obs_error, rtps, "):
        make_filter("lpf", inflation=2.0)
    with pytest.raises(ConfigError, match=r"^--method pf: localization_km: not a parameter of filter 'pf'"):
        make_filter("pf", "--method pf", localization_km=20.0)
    assert [name_of(make_filter(name)) for name in FILTERS] == list(FILTERS)
    assert Settings(make_filter("letkf")).options() == {"method": "letkf", "obs_error": 0.1, "localization_km": 50.0,
                                                        "localization_m": 100.0, "inflation": 1.0, "rtps": 0.0, "adaptive_inflation": True,
                                                        "propagation": True, "sensor": dataclasses.asdict(Sensor())}


def test_problems_name_their_key():
    assert Letkf(inflation=0.5).problems() == ["inflation: must be >= 1, got 0.5"]
    assert LocalParticleFilter(localization_km=0.0, jitter=-1.0).problems() == ["localization_km: must be a positive number, got 0.0",
                                                                                 "jitter: must be a finite number from 0 to 10, got -1.0"]
    assert ParticleFilter(obs_error=float("nan"), resampling="lottery").problems()[0].startswith("obs_error: ")
    assert ParticleFilter(resampling="lottery").problems()[0].startswith("resampling: must be one of systematic")
    assert all(not cls().problems() for cls in FILTERS.values())


def test_an_unknown_method_is_refused_naming_the_known_ones():
    with pytest.raises(ConfigError, match=r"^method: unknown filter 'bogus' \(known: lpf, pf, letkf\)$"):
        make_filter("bogus")


@pytest.mark.parametrize("command", [["assimilate", "--prior", "p.nc", "--obs", "o.nc", "-o", "a.nc"],
                                     ["cycle", "--ocean", "ocean", "--scenario", "s.yaml", "--planner", "random", "-o", "out"]])
def test_the_cli_refuses_an_unknown_method(tmp_path, command):
    result = CliRunner().invoke(app, [*command, "--method", "bogus"])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [f"error: Invalid value for '--method': 'bogus' is not one of 'lpf', 'pf', 'letkf'. "
                                                  f"(see auvplan {command[0]} --help)"]


@pytest.mark.parametrize("method, option", [("lpf", ["--inflation", "2"]), ("pf", ["--localization-km", "20"]), ("letkf", ["--jitter", "0.2"])])
def test_the_cli_refuses_an_option_the_filter_does_not_use(tmp_path, method, option):
    result = CliRunner().invoke(app, ["assimilate", "--prior", "p.nc", "--obs", "o.nc", "-o", str(tmp_path / "a.nc"), "--method", method, *option])
    key = option[0].removeprefix("--").replace("-", "_")
    assert result.exit_code == 2 and not (tmp_path / "a.nc").exists()
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --method {method}: {key}: not a parameter of filter '{method}'"), lines


@dataclass(frozen=True)
class Nudge(Filter):
    """A toy filter: every member moves by ``shift`` wherever a frame has observations."""

    shift: float = 0.0

    def problems(self):
        return super().problems() + ([] if np.isfinite(self.shift) else [f"shift: must be finite, got {self.shift}"])

    def analyse(self, X, HX, y, taper, rng, client=None):
        return X + self.shift, float(X.shape[0])


def test_a_filter_registered_in_the_table_runs_through_the_window(monkeypatch):
    monkeypatch.setitem(FILTERS, "nudge", Nudge)
    chosen = make_filter("nudge", shift=0.5)
    assert chosen == Nudge(shift=0.5) and name_of(chosen) == "nudge"
    prior = tiny_prior()
    result = run_window(prior, two_samples(prior), Settings(chosen, propagation=False), np.random.default_rng(0))
    change = np.nanmax(np.abs(result.mean - result.prior_mean), axis=(1, 2, 3))
    np.testing.assert_allclose(change, [0.5, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(result.obs_analysis - result.obs_background, 0.5, atol=1e-12)
    assert Nudge(shift=np.inf).problems() == ["shift: must be finite, got inf"]
