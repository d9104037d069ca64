"""The rich tables and one-line summaries the command line prints (no science, no I/O)."""

from __future__ import annotations

from pathlib import Path

from rich.table import Table


def metrics_table(metrics: dict[str, dict[str, float]], title: str) -> Table:
    """The paper's Table 5 layout for one planner: a row per AUV and one for the fleet."""
    from auvplan.planners.metrics import METRICS

    headers = ("reward", "length (km)", "speed (km/h)", "time (h)", "reward / h", "compute (s)")
    table = Table(title=title, title_justify="left")
    table.add_column("")
    for header in headers:
        table.add_column(header, justify="right")
    for name, row in metrics.items():
        style = "bold" if name == "fleet" else None
        table.add_row(name, *(f"{row[key]:.2f}" if key != "computation_time_s" else f"{row[key]:.3f}" for key in METRICS), style=style)
    return table


def assimilation_table(scored, method: str) -> Table:
    """Prior against analysis RMSE per path set, with the improvement over the first set (Table 3 layout)."""
    table = Table(title=f"RMSE against the truth ({method}; per layer over all analysis steps, averaged over layers)", title_justify="left")
    for column in ("observations", "samples", "prior (°C)", "analysis (°C)", "vs prior", "vs first"):
        table.add_column(column, justify="right" if column != "observations" else "left")
    first = scored[0].score_analysis
    for item in scored:
        if item.score_analysis is None:
            table.add_row(item.paths.name, str(item.observations.value.size), "—", "—", "—", "—")
            continue
        versus_prior = 100 * (1 - item.score_analysis / item.score_prior)
        versus_first = "—" if item is scored[0] else f"{100 * (1 - item.score_analysis / first):+.1f} %"
        table.add_row(
            item.paths.name,
            str(item.observations.value.size),
            f"{item.score_prior:.4f}",
            f"{item.score_analysis:.4f}",
            f"{versus_prior:+.1f} %",
            versus_first,
        )
    return table


def field_table(ds, path: Path) -> Table:
    """A rich table of a dataset's gridded variables: dims, units, min, mean, max over finite values."""
    title = f"{path}  ·  " + "  ".join(f"{d}={n}" for d, n in ds.sizes.items())
    tables = [str(name) for name, var in ds.data_vars.items() if var.dims == ("quantile",)]
    caption = f"plus {len(tables)} RankGauss tables of {ds.sizes['quantile']} quantiles" if tables else None
    table = Table(title=title, title_justify="left", caption=caption, caption_justify="left")
    table.add_column("variable", no_wrap=True)
    table.add_column("dims", no_wrap=True)
    table.add_column("units")
    for column in ("min", "mean", "max", "finite"):
        table.add_column(column, justify="right")
    import numpy as np  # not at the top: the CLI imports this module at start

    for name, var in ds.data_vars.items():
        if name in tables:
            continue
        values = np.asarray(var.values, dtype=float) if var.dtype.kind in "fiu" else np.array([np.nan])
        finite = values[np.isfinite(values)]
        stats = [f"{f(finite):.3g}" for f in (np.min, np.mean, np.max)] if finite.size else ["", "", ""]
        share = f"{100 * finite.size / values.size:.0f}%" if values.size else "empty"
        table.add_row(str(name), ",".join(map(str, var.dims)), str(var.attrs.get("units", "")), *stats, share)
    return table


def field_summary(field, path: Path) -> str:
    """One line on a freshly written field.nc."""
    sizes = field.sizes
    water = float(field["mask"].mean()) * 100
    flow = "with currents" if "u" in field else "no currents"
    return (
        f"wrote {path}: {sizes['time']} frames × {sizes['depth']} layers × {sizes['lat']} lat × {sizes['lon']} lon, "
        f"{water:.0f}% water, {flow}  (details: auvplan info {path})"
    )
