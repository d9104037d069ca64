"""The tables and summary lines the command line prints."""

import io
from pathlib import Path

import numpy as np
import xarray as xr
from rich.console import Console

from auvplan.planners.metrics import METRICS
from auvplan.summaries import field_summary, field_table, metrics_table


def rendered(table) -> str:
    console = Console(width=200, record=True, file=io.StringIO())  # recorded, not shown
    console.print(table)
    return console.export_text()


def test_metrics_table_has_a_row_per_auv_and_the_fleet():
    metrics = {name: {key: float(i + 1) for key in METRICS} for i, name in enumerate(["auv 1", "auv 2", "fleet"])}
    text = rendered(metrics_table(metrics, "greedy on tiny"))
    assert "greedy on tiny" in text
    rows = [line for line in text.splitlines() if line.strip("│ ").startswith(("auv", "fleet"))]
    assert len(rows) == 3 and "3.00" in rows[-1]


def test_field_table_counts_finite_values_and_skips_quantile_tables():
    ds = xr.Dataset({"temp": (("lat", "lon"), np.array([[1.0, np.nan], [3.0, 5.0]]), {"units": "degC"}),
                     "temp_rg_quantiles": (("quantile",), np.zeros(4))})
    text = rendered(field_table(ds, Path("f.nc")))
    assert "75%" in text and "degC" in text and "plus 1 RankGauss tables of 4 quantiles" in text
    assert "temp_rg_quantiles" not in text.split("plus")[0]


def test_field_summary_is_one_line():
    field = xr.Dataset({"mask": (("depth", "lat", "lon"), np.array([[[1, 0], [1, 1]]])), "u": ((), 0.0)},
                       coords={"time": np.arange(3), "depth": [0.0], "lat": [0.0, 1.0], "lon": [0.0, 1.0]})
    line = field_summary(field, Path("field.nc"))
    assert "\n" not in line and "3 frames × 1 layers × 2 lat × 2 lon, 75% water, with currents" in line


def test_field_table_summarises_datetimes_by_their_stamps():
    stamps = np.array(["2020-07-01T00", "NaT", "2020-07-01T12", "2020-07-01T18"], "datetime64[ns]")
    ds = xr.Dataset({"obs_time": (("obs",), stamps), "lag": (("obs",), np.array([1, 2, 3, 6], "timedelta64[h]"))})
    row = next(line for line in rendered(field_table(ds, Path("a.nc"))).splitlines() if "obs_time" in line)
    assert "2020-07-01T00:00" in row and "2020-07-01T10:00" in row and "2020-07-01T18:00" in row and "75%" in row
    lag = next(line for line in rendered(field_table(ds, Path("a.nc"))).splitlines() if "lag" in line)
    assert [cell.strip() for cell in lag.split("│")[3:8]] == ["h", "1", "3", "6", "100%"]


def test_field_table_wraps_a_long_value_instead_of_cutting_it():
    name, units = "a_variable_with_a_name_far_longer_than_any_column", "kilograms per square metre per fortnight"
    ds = xr.Dataset({name: (("x",), np.arange(3.0), {"units": units})})
    console = Console(width=60, record=True, file=io.StringIO())
    console.print(field_table(ds, Path("f.nc")))
    text = console.export_text()
    assert "…" not in text
    cells = [line.split("│") for line in text.splitlines() if line.startswith("│")]
    assert "".join(cell[1].strip() for cell in cells) == name and " ".join(cell[3].strip() for cell in cells).split() == units.split()
