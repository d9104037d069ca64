"""The rich tables and one-line summaries the command line prints (no science, no I/O)."""

from __future__ import annotations

from pathlib import Path

from rich.table import Table


def metrics_table(metrics: dict[str, dict[str, float]], title: str) -> Table:
    """The paper's Table 5 layout for one planner: a row per AUV and one for the fleet."""
    from auvplan.planners.metrics import METRICS

    headers = ("reward", "length (km)", "speed (km/h)", "time (h)", "reward / h", "compute (s)")
    table = Table(title=title, title_justify="left")
    table.add_column("", overflow="fold")
    for header in headers:
        table.add_column(header, justify="right", overflow="fold")
    for name, row in metrics.items():
        style = "bold" if name == "fleet" else None
        table.add_row(name, *(f"{row[key]:.2f}" if key != "computation_time_s" else f"{row[key]:.3f}" for key in METRICS), style=style)
    return table


def assimilation_table(records, method: str) -> Table:
    """Prior against analysis RMSE per path set (:class:`~auvplan.contracts.ScoredPaths` records), with the improvement over
    the first set (Table 3 layout); with twin scores (``assimilate --twins``), each set's mean RMSE over the twin truths and
    its gain over the first set's ± 95 % CI."""
    from auvplan.contracts import set_names
    from auvplan.stats import gain_percent, paired_gains  # scipy: imported when a table is drawn

    first_twins = records[0].twin_scores
    title = f"RMSE against the truth ({method}; per layer over all analysis steps, averaged over layers)"
    if first_twins is not None:
        title += f"; twins: mean over {len(first_twins)} twin truths, gain ± 95 % CI paired by twin"
    table = Table(title=title, title_justify="left")
    columns = ["observations", "samples", "prior (°C)", "analysis (°C)", "vs prior", "vs first"]
    if first_twins is not None:
        columns += ["twins (°C)", "twins vs first"]
    for column in columns:
        table.add_column(column, justify="right" if column != "observations" else "left", overflow="fold")
    first = records[0].score
    for name, item in zip(set_names(records), records):
        if item.score is None:
            cells = ["—"] * 4
        else:
            versus_first = "—" if item is records[0] else f"{gain_percent(item.score, first):+.1f} %"
            cells = [f"{item.score_prior:.4f}", f"{item.score:.4f}", f"{gain_percent(item.score, item.score_prior):+.1f} %", versus_first]
        if item.twin_scores is not None:
            gain, half = paired_gains(item.twin_scores, first_twins)
            cells += [f"{sum(item.twin_scores) / len(item.twin_scores):.4f}", "—" if item is records[0] else f"{gain:+.1f} ± {half:.1f} %"]
        table.add_row(name, str(item.n_obs), *cells)
    return table


def field_table(ds, path: Path) -> Table:
    """A rich table of a dataset's gridded variables: dims, units, min, mean, max and the share of finite values.

    Numbers are summarised over their finite values; datetimes (``datetime64``) by their earliest, mean
    and latest stamp (UTC, to the minute) over the stamps that are not NaT; durations (``timedelta64``) in
    hours. A cell too wide for the table wraps onto more lines instead of being cut.
    """
    title = f"{path}  ·  " + "  ".join(f"{d}={n}" for d, n in ds.sizes.items())
    tables = [str(name) for name, var in ds.data_vars.items() if var.dims == ("quantile",)]
    caption = f"plus {len(tables)} RankGauss tables of {ds.sizes['quantile']} quantiles" if tables else None
    table = Table(title=title, title_justify="left", caption=caption, caption_justify="left")
    for column in ("variable", "dims", "units"):
        table.add_column(column, overflow="fold")
    for column in ("min", "mean", "max", "finite"):
        table.add_column(column, justify="right", overflow="fold")
    for name, var in ds.data_vars.items():
        if name in tables:
            continue
        units, stats, finite, size = _summary(var)
        share = f"{100 * finite / size:.0f}%" if size else "empty"
        table.add_row(str(name), ",".join(map(str, var.dims)), units, *(stats if finite else ["", "", ""]), share)
    return table


def _summary(var) -> tuple[str, list[str], int, int]:
    """Units, [min, mean, max] as text, count of finite values and size of one variable (see :func:`field_table`)."""
    import numpy as np  # not at the top: the CLI imports this module at start

    kind = var.dtype.kind
    if kind in "fiu":
        try:
            low, mean, high, finite, size = _stats(var)
        except _Ragged:  # a NetCDF-4 variable-length (VLEN) variable: xarray gives its base type, each value is an array
            return str(var.attrs.get("units", "")), ["(variable-length)", "", ""], 0, max(int(var.size), 1)
        return str(var.attrs.get("units", "")), [f"{v:.3g}" for v in (low, mean, high)], finite, size
    if kind == "M":  # NaT → NaN; ns since the epoch, summarised as numbers, shown as stamps
        low, mean, high, finite, size = _stats(var.astype("datetime64[ns]").astype(np.int64).where(var.notnull()))
        stamps = [str(np.datetime64(int(v), "ns").astype("datetime64[m]")) if np.isfinite(v) else "" for v in (low, mean, high)]
        return "UTC", stamps, finite, size
    if kind == "m":
        low, mean, high, finite, size = _stats(var.astype("timedelta64[ns]").astype(np.int64).where(var.notnull()) / 3.6e12)
        return "h", [f"{v:.3g}" for v in (low, mean, high)], finite, size
    return str(var.attrs.get("units", "")), ["", "", ""], 0, max(int(var.size), 1)


class _Ragged(Exception):
    """A variable whose values are arrays of their own (NetCDF-4 VLEN), not numbers."""


BLOCK_VALUES = 1 << 20  # values read at a time by :func:`_stats`: a variable of any size is summarised in bounded memory


def _stats(var) -> tuple[float, float, float, int, int]:
    """Minimum, mean, maximum and count of the finite values of a (lazy) variable, and its size, read in blocks
    of its leading dimensions of at most about :data:`BLOCK_VALUES` values each."""
    import numpy as np  # not at the top: the CLI imports this module at start

    size = int(var.size)
    if size == 0:
        return np.nan, np.nan, np.nan, 0, 0
    lead = next((k for k in range(var.ndim) if int(np.prod(var.shape[k:])) <= BLOCK_VALUES), max(var.ndim - 1, 0))
    low, high, total, finite = np.inf, -np.inf, 0.0, 0
    for index in np.ndindex(*var.shape[:lead]):
        block = np.asarray(var[index].values)
        if block.dtype.kind == "O":
            raise _Ragged
        block = block.astype(float)
        good = block[np.isfinite(block)]
        if good.size:
            low, high, total, finite = min(low, good.min()), max(high, good.max()), total + good.sum(), finite + good.size
    return low, total / max(finite, 1), high, finite, size


def field_summary(field, path: Path) -> str:
    """One line on a freshly written field.nc."""
    sizes = field.sizes
    water = float(field["mask"].mean()) * 100
    flow = "with currents" if "u" in field else "no currents"
    tables = (f", information tables of {field['info_gain'].attrs.get('members', '?')} members on {sizes['mode']} EOF modes (info reward, "
              "info-greedy, info-rollout)" if "info_gain" in field else ", no information tables (prep with --ensemble for the info reward)")
    return (
        f"wrote {path}: {sizes['time']} frames × {sizes['depth']} layers × {sizes['lat']} lat × {sizes['lon']} lon, "
        f"{water:.0f}% water, {flow}{tables}  (details: auvplan info {path})"
    )
