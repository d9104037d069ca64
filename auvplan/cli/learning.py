"""``auvplan train`` and ``auvplan sweep``: learning the planner."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from auvplan.cli.app import app, console, err_console, handle_errors, progress
from auvplan.cli.help import examples
from auvplan.cli.options import Core, Device, FieldOption, ScenarioOption, ThreadsOption


@app.command(epilog=examples(
    'auvplan train --field field.nc --scenario examples/scenarios/table4.yaml -o run/',
    'auvplan train --field field.nc --scenario S.yaml --config examples/train/cpu.yaml --max-minutes 30 -o run/ --resume',
))
@handle_errors
def train(
    field: FieldOption,
    scenario: ScenarioOption,
    output: Annotated[Path, typer.Option("--output", "-o", help="Run folder: checkpoint.pt, best.pt, train_log.csv, config.yaml.")],
    config: Annotated[Path | None, typer.Option(help="Training YAML (examples/train/); default: the paper's Table 1.")] = None,
    agent: Annotated[Core | None, typer.Option(help="Core: gru (GE-D3QN), lstm (LE-D3QN), rnn (RE-D3QN) or none (D3QN).")] = None,
    episodes: Annotated[int | None, typer.Option(help="Total episodes of the run (also when resuming).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of every generator of the run (default 0; with --resume, the run's own).")] = None,
    device: Annotated[Device, typer.Option(help="Where to train: auto (CUDA when available), cpu or cuda.")] = "auto",
    resume: Annotated[bool, typer.Option(help="Continue the run in OUTPUT from its last checkpoint.")] = False,
    max_minutes: Annotated[float | None, typer.Option(help="Stop after this many minutes of training (the config's max_minutes).")] = None,
    tensorboard: Annotated[Path | None, typer.Option(help="Also write TensorBoard scalars to this folder (needs the tensorboard package).")] = None,
    threads: ThreadsOption = None,
) -> None:
    """Train GE-D3QN or a baseline on a field and scenario; Ctrl-C saves a checkpoint."""
    import math

    from auvplan.steps import train as step

    with progress("training", unit="episodes") as bar:

        def on_round(trainer, rows):
            loss = rows[-1].loss
            rate = trainer.env_steps / max(trainer.wall_time, 1e-9)
            bar.update(completed=trainer.episodes, total=trainer.config.episodes, detail=(
                f"episode {trainer.episodes} · fleet reward {rows[-1].fleet_reward:7.1f} · ε {rows[-1].epsilon:.3f} · "
                f"loss {'—' if math.isnan(loss) else f'{loss:.3f}'} · {rate:,.0f} env-steps/s"))

        result = step.run(field, scenario, output, config_path=config, agent=agent, episodes=episodes, seed=seed, device=device,
                          resume=resume, on_round=on_round, max_minutes=max_minutes, tensorboard=tensorboard,
                          threads=threads)
    best = f"; best policy {result.best} (ε = 0 fleet reward {result.best_eval:.1f})" if result.best else ""
    console.print(f"{result.episodes} episodes, {result.gradient_steps} gradient steps; checkpoint {result.checkpoint}{best}, "
                  f"log {result.run_dir / step.LOG}", highlight=False, soft_wrap=True)
    if result.stopped_by is not None:
        err_console.print(f"stopped by signal {result.stopped_by}: checkpoint saved; continue with --resume", highlight=False)
        raise typer.Exit(128 + result.stopped_by)


@app.command(epilog=examples(
    'auvplan sweep examples/sweeps/scenario1.yaml -o sweep/ --local',
))
@handle_errors
def sweep(
    config: Annotated[Path, typer.Argument(help="Sweep YAML: field, scenarios, agents, seeds (examples/sweeps/).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Sweep folder: <scenario>/runs/<agent>-s<seed>/ per run, sweep.json.")],
    address: Annotated[str | None, typer.Option(help="Ray cluster to run on (e.g. auto or ray://head:10001); default: a local Ray.")] = None,
    workers: Annotated[int | None, typer.Option(help="CPUs of the local Ray (default: all cores).")] = None,
    local: Annotated[bool, typer.Option("--local", help="No Ray: run one after another in this process (debugging).")] = False,
) -> None:
    """Train a grid of (scenario, agent, seed) runs in parallel on Ray; rerun to resume."""
    from rich.table import Table

    from auvplan.steps import sweep as step

    with progress("sweep", unit="runs") as bar:

        def on_run(status, finished, total):
            wall = "" if status.wall_s is None else f", {status.wall_s:.1f} s"
            detail = status.error or f"{status.episodes} episodes{wall}"
            bar.print(f"{status.name}: {status.status} ({detail})")
            bar.update(completed=finished, total=total, detail=status.name)

        result = step.run(config, output, address=address, workers=workers, local=local, on_run=on_run)
    table = Table(
        title=f"sweep in {output}", title_justify="left", caption=f"status of every run: {output / step.SWEEP_FILE}", caption_justify="left"
    )
    for column in ("scenario", "agent", "seed", "status", "episodes", "wall (s)", "error"):
        table.add_column(column, justify="right" if column in ("seed", "episodes", "wall (s)") else "left")
    for run in result.runs:
        style = {"failed": "red", "stopped": "yellow", "pending": "dim"}.get(run.status)
        wall = "—" if run.wall_s is None else f"{run.wall_s:.1f}"
        table.add_row(run.scenario, run.agent, str(run.seed), run.status, str(run.episodes or "—"), wall, escape(run.error or ""), style=style)
    console.print(table)
    if result.stopped_by is not None:
        err_console.print(f"stopped by signal {result.stopped_by}: checkpoints saved; rerun the same command to resume", highlight=False)
        raise typer.Exit(128 + result.stopped_by)
    if result.failed:
        err_console.print(f"[bold red]error:[/] {len(result.failed)} of {len(result.runs)} runs failed (see the table); "
                          "fix the cause and rerun the same command: finished runs are kept", highlight=False, soft_wrap=True)
        raise typer.Exit(2)

