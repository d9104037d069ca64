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


def through_a_terminal(args: list[str], columns: int = 80) -> str:
    """stdout of ``python -m auvplan ARGS`` on a pseudo-terminal ``columns`` wide, without its colour codes."""
    import fcntl
    import os
    import pty
    import re
    import struct
    import subprocess
    import sys
    import termios

    main, child = pty.openpty()
    fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "NO_COLOR", "TERM")} | {"TERM": "xterm-256color"}
    process = subprocess.Popen([sys.executable, "-m", "auvplan", *args], stdout=child, stderr=subprocess.PIPE, env=env)
    os.close(child)
    chunks = []
    while True:
        try:
            chunk = os.read(main, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(main)
    assert process.wait() == 0, process.stderr.read().decode()
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode()).replace("\r", "")


def first_column(text: str) -> str:
    """The first column's cells of every row of a rich table, joined without spaces (a folded cell spans several lines)."""
    return "".join(line.split("│")[1].replace(" ", "") for line in text.splitlines() if line.startswith("│"))


def test_assimilate_names_rows_by_planner_and_wraps_at_80_columns_and_prints_whole_rows_in_a_log(tiny_ocean_dir, tmp_path):
    import subprocess
    import sys

    import yaml

    from auvplan.steps import plan as plan_step
    from auvplan.steps import prep as prep_step

    field = tmp_path / "field.nc"
    prep_step.run(tiny_ocean_dir / "forecast.nc", field)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"steps": 4, "fleet": {"heading_deg": 180.0, "starts": [[116.5, 16.0, 3], [116.5, 17.0, 4]]}}))
    sets = {"p-random-with-a-long-name.nc": ("random", 0), "p-greedy-seed-0.nc": ("greedy", 0), "p-greedy-seed-1.nc": ("greedy", 1)}
    for name, (planner, seed) in sets.items():
        plan_step.run(field, scenario, tmp_path / name, planner=planner, seed=seed, truth=tiny_ocean_dir / "truth.nc")
    first, *others = (str(tmp_path / name) for name in sets)
    args = ["assimilate", "--prior", str(tiny_ocean_dir / "ensemble.nc"), "--obs", first, *[a for o in others for a in ("--compare", o)],
            "--truth", str(tiny_ocean_dir / "truth.nc"), "--twins", "2", "-o", str(tmp_path / "analysis.nc")]
    shown = through_a_terminal(args)
    expected = ["random", "greedy (p-greedy-seed-0.nc)", "greedy (p-greedy-seed-1.nc)"]
    assert max(len(line) for line in shown.splitlines()) <= 80 and "…" not in shown, shown
    assert first_column(shown).endswith("".join(expected).replace(" ", "")), shown  # after the header's "observations"
    logged = subprocess.run([sys.executable, "-m", "auvplan", *args, "--overwrite"], capture_output=True, text=True, check=True).stdout
    assert "\x1b" not in logged and "…" not in logged
    rows = [line.split("│")[1].strip() for line in logged.splitlines() if line.startswith("│")]
    assert rows[-3:] == expected, logged  # one line a row: nothing folded, nothing cut
