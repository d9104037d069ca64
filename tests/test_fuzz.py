"""Fuzzing the promise (issue 27): a scenario YAML or a NetCDF file, however malformed, gives either success or
exit 2 with one 'error:' line — never a traceback, never an internal error (exit 1).

Hypothesis draws the inputs: scenarios from a valid one with keys replaced by values of every type (extreme
numbers, text, lists, mappings), keys repeated, unknown keys; numbers typed into the YAML in every form YAML 1.1
reads (hex, sexagesimal, 5,000 digits, .nan) and numeric options of every magnitude (issue 42); NetCDF files with every dtype, packing
attribute, unit, coordinate order and value a reader may meet. Only the promise is asserted, not messages.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from auvplan.cli import app
from tests.conftest import message_lines

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

pytestmark = pytest.mark.slow
runner = CliRunner()
FUZZ = settings(deadline=None, max_examples=250, suppress_health_check=list(HealthCheck), derandomize=True)


def kept_promise(*args) -> None:
    """Exit 0, or exit 2 with exactly one line starting 'error:'; never a traceback or an internal error."""
    result = runner.invoke(app, [str(a) for a in args])
    lines = message_lines(result.output)
    assert "Traceback" not in result.output and "internal error" not in result.output, result.output
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    if result.exit_code == 2:
        assert len(lines) == 1 and lines[0].startswith("error:"), result.output


# ---------------------------------------------------------------- scenarios

SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.sampled_from([0, -1, 1e308, -1e308, 1e-300, 0.5, 7.0]),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=12)
KEYS = ["name", "currents", "step_hours", "steps", "vertical_cell_km", "start_jitter_km", "region", "rewards", "obstacles", "fleet",
        "fleet.starts", "fleet.heading_deg", "fleet.pitch_deg", "fleet.speed_kmh", "region.lon", "region.lat", "region.layers",
        "rewards.sampling", "rewards.d_min_km", "rewards.penalty", "rewards.info_scale", "obstacles.spheres", "obstacles.cuboids",
        "obstacles.dynamic", "bogus", "fleet.bogus"]
VALID = {"name": "fuzz", "fleet": {"starts": [[112.5, 17.5, 2], [112.8, 17.8, 3]], "heading_deg": 90.0}}


def _set(data: dict, dotted: str, value) -> None:
    *parents, last = dotted.split(".")
    for key in parents:
        data = data.setdefault(key, {}) if isinstance(data.get(key, {}), dict) else {}
    data[last] = value


@st.composite
def scenario_texts(draw) -> str:
    data = yaml.safe_load(yaml.safe_dump(VALID))
    for key in draw(st.lists(st.sampled_from(KEYS), max_size=4)):
        _set(data, key, draw(VALUES))
    text = yaml.safe_dump(data, allow_unicode=True)
    if draw(st.booleans()):  # a key given twice, or text that is no YAML at all
        text += draw(st.sampled_from(["name: again\n", "fleet: {starts: []}\n", "\t: [\n", "x: *nowhere\n", "!!python/object:os.system {}\n"]))
    return text


@pytest.fixture(scope="module")
def small_field(tmp_path_factory) -> Path:
    from tests.env.conftest import make_field

    path = tmp_path_factory.mktemp("fuzz") / "field.nc"
    make_field().to_netcdf(path)
    return path


@FUZZ
@given(text=scenario_texts())
def test_any_scenario_keeps_the_promise(small_field, text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.yaml"
        path.write_text(text)
        kept_promise("scenario", path)
        kept_promise("scenario", path, "--field", small_field)


# ---------------------------------------------------------------- YAML numbers and option magnitudes (issue 42)

# numbers as a user types them into YAML: YAML 1.1's hex, octal, binary and sexagesimal forms, huge and tiny ones,
# non-finite ones, integers beyond a float or beyond Python's 4,300-digit int()
NUMBER_TEXTS = st.one_of(
    st.sampled_from(["0x1F", "0o17", "017", "0b101", "1:30", "1:30.5", "-1:00", "1e400", "-1e400", "1.0e+308", "1.0e-300", ".inf",
                     "-.inf", ".nan", "1_000", "+12", "-0", "9" * 400, "9" * 5000, "0.0", "1.5e+09"]),
    st.integers(-10**40, 10**40).map(str), st.floats().map(repr))
NUMBER_KEYS = ["step_hours", "steps", "vertical_cell_km", "start_jitter_km", "rewards: {k_collab", "rewards: {penalty", "rewards: {d_min_km",
               "fleet: {speed_kmh", "fleet: {heading_deg"]


@FUZZ
@given(key=st.sampled_from(NUMBER_KEYS), number=NUMBER_TEXTS)
def test_any_yaml_number_keeps_the_promise(small_field, key, number):
    valid = {k: v for k, v in VALID.items() if not (key.startswith("fleet") and k == "fleet")}
    line = f"{key}: {number}}}" if "{" in key else f"{key}: {number}"
    if key.startswith("fleet"):
        line = line[:-1] + f", starts: {VALID['fleet']['starts']}}}"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.yaml"
        path.write_text(yaml.safe_dump(valid) + line + "\n")
        kept_promise("scenario", path, "--field", small_field)


OPTION_VALUES = st.one_of(st.sampled_from(["inf", "-inf", "nan", "1e308", "-1e308", "1e-300", "0", "-1", str(2**32), str(2**64), str(2**70),
                                           "1e9", "4294967295"]),
                          st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-10**25, 10**25).map(str))


@settings(deadline=None, max_examples=40, suppress_health_check=list(HealthCheck), derandomize=True)
@given(option=st.sampled_from(["--sensor-noise", "--position-error-m", "--seed"]), value=OPTION_VALUES)
def test_any_option_magnitude_keeps_the_promise(small_field, option, value):
    with tempfile.TemporaryDirectory() as folder:
        scenario = Path(folder) / "s.yaml"
        scenario.write_text(yaml.safe_dump(VALID))
        kept_promise("plan", "--field", small_field, "--scenario", scenario, "--planner", "random", "-o", Path(folder) / "p.nc", f"{option}={value}")


# ---------------------------------------------------------------- NetCDF readers

DTYPES = ["f4", "f8", "i2", "i4", "u1", "i1", str]
ATTRIBUTE_VALUES = st.sampled_from([0.0, 0.001, 1.0, -1.0, 1e30, math.nan, math.inf, "0.01", "x", 100, np.int16(-32767)])
UNITS = st.sampled_from(["degC", "K", "kelvin", "", "degrees_C", "m s-1", 7])


@st.composite
def forecasts(draw) -> dict:
    """The recipe of a small, possibly malformed, forecast file."""
    shape = tuple(draw(st.integers(1, 4)) for _ in range(4))
    return {
        "shape": shape, "dtype": draw(st.sampled_from(DTYPES)), "units": draw(UNITS),
        "attrs": draw(st.dictionaries(st.sampled_from(["scale_factor", "add_offset", "_FillValue", "missing_value", "valid_min",
                                                         "valid_max", "standard_name"]), ATTRIBUTE_VALUES, max_size=3)),
        "values": draw(st.sampled_from(["smooth", "nan", "huge", "sentinel", "kelvin", "zeros"])),
        "coords": {axis: draw(st.sampled_from(["ascending", "descending", "repeated", "nan", "text", "0-360"]))
                   for axis in ("time", "depth", "lat", "lon")},
        "time_units": draw(st.sampled_from(["hours since 2020-01-01", "days since 1-1-1", "hours", "fortnights since then", ""])),
        "time_range": draw(st.sampled_from([None, "yesterday", -1.0])),
        "chunked_unwritten": draw(st.booleans()) and draw(st.booleans()),
    }


def _axis(kind: str, size: int, start: float, step: float) -> np.ndarray:
    values = start + step * np.arange(size, dtype=float)
    return {"ascending": values, "descending": values[::-1], "repeated": np.full(size, start), "nan": np.where(np.arange(size) == 0, np.nan, values),
            "text": values, "0-360": values + 250.0}[kind]


def write_forecast(path: Path, recipe: dict) -> Path:
    T, L, H, W = recipe["shape"]
    with netCDF4.Dataset(path, "w") as ds:
        for name, size, start, step in (("time", T, 0.0, 12.0), ("depth", L, 0.5, 10.0), ("lat", H, 17.0, 0.5), ("lon", W, 112.0, 0.5)):
            ds.createDimension(name, size)
            kind = recipe["coords"][name]
            var = ds.createVariable(name, str if kind == "text" else "f8", (name,))
            values = _axis(kind, size, start, step)
            for i, value in enumerate(values):
                var[i] = f"{value}" if kind == "text" else value
            var.units = {"time": recipe["time_units"], "depth": "m", "lat": "degrees_north", "lon": "degrees_east"}[name]
            if name == "time" and recipe["time_range"] is not None:
                var.setncattr_string("valid_min", recipe["time_range"]) if isinstance(recipe["time_range"], str) else setattr(var, "valid_min", -1.0)
        _temperature(ds, recipe)
    return path


def _temperature(ds, recipe: dict) -> None:
    shape, dtype = recipe["shape"], recipe["dtype"]
    chunks = {"chunksizes": shape, "zlib": True} if recipe["chunked_unwritten"] and dtype is not str else {}
    var = ds.createVariable("t", dtype, ("time", "depth", "lat", "lon"), **chunks)
    var.set_auto_maskandscale(False)
    for key, value in recipe["attrs"].items():
        if key == "_FillValue":
            continue  # only settable at creation; missing_value stands in for it
        var.setncattr_string(key, value) if isinstance(value, str) else var.setncattr(key, value)
    if recipe["units"] is not None:
        var.setncattr("units", recipe["units"])
    if recipe["chunked_unwritten"] and dtype is not str:
        return
    base = {"smooth": 20.0 + np.linspace(0, 5, int(np.prod(shape))).reshape(shape), "nan": np.full(shape, np.nan), "huge": np.full(shape, 1e31),
            "sentinel": np.full(shape, -10.0), "kelvin": np.full(shape, 293.0), "zeros": np.zeros(shape)}[recipe["values"]]
    if dtype is str:
        for index in np.ndindex(*shape):
            var[index] = f"{base[index]:.1f}"
    else:
        with np.errstate(invalid="ignore", over="ignore"):  # 1e31 as an integer: whatever the cast makes of it
            var[:] = np.nan_to_num(base, nan=0.0).astype(dtype) if np.dtype(dtype).kind in "iu" else base.astype(dtype)


@FUZZ
@given(recipe=forecasts())
def test_any_netcdf_keeps_the_promise_of_every_reader(recipe):
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        try:
            forecast = write_forecast(folder / "forecast.nc", recipe)
        except (ValueError, TypeError, RuntimeError, OverflowError):
            return  # netCDF4 itself refuses to write this combination: nothing to read
        kept_promise("info", forecast)
        kept_promise("prep", forecast, "-o", folder / "field.nc", "--frames", "2", "--interval", "6h")
        kept_promise("assimilate", "--prior", forecast, "--obs", forecast, "--members", "2", "-o", folder / "analysis.nc")
        if (folder / "field.nc").exists():
            kept_promise("info", folder / "field.nc")
