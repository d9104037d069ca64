"""Episodes and gradient steps per minute of a ``cpu.yaml`` training run, and
where its time goes, for this checkout and a baseline commit in the same invocation.

Each run is an ordinary ``auvplan train`` run (:func:`auvplan.agents.runs.run`, the code's own
``examples/train/cpu.yaml`` with ``episodes`` set to ``(--warmup + --rounds) × n_envs`` and no
minute cap) of Table 4's fleet on a synthetic ocean (``auvplan synth WORK/ocean --seed 0``, prepped
with ``--ensemble``), once with ``sampling: gradient`` (examples/scenarios/table4.yaml) and once
with ``sampling: info`` (table4-info.yaml). The first ``--warmup`` rounds (the replay filling,
the first updates) are not counted; the window is the remaining rounds and the final checkpoint.

The breakdown by phase (``env`` steps, resets and masks; ``act``: network calls and choices;
``replay``: recording, storing, sampling, rebuilding batches; ``update``; ``eval``: the ε = 0
rounds; ``io``: log, best.pt, checkpoints; ``other``: the rest of the window) comes from the
trainer's own timers (:attr:`auvplan.agents.trainer.Trainer.clock`) where the code has them, and
from wrappers around the same functions for a commit from before them. Time is exclusive: a phase
inside another is subtracted from it, except inside ``eval``, which counts whole.

Every run is a fresh process (``PYTHONPATH`` = the code's folder) with ``--threads`` torch
threads; baseline and new runs alternate (the order flips every repeat), so load from other jobs
hits both alike; each figure is the median (and the best) over ``--repeats``, and the ratios are of
the runs paired within a repeat. Per minute of wall time (what a user waits) and of the process's CPU
time (steadier on a shared machine: waiting for a core is not counted). The baseline's worktree is made with ``git worktree add --detach``
when missing.

    .venv/bin/python -m benchmarks.throughput [--work results/throughput] [--baseline 9d3f866] [--baseline-dir DIR]
        [--rounds 8] [--warmup 2] [--repeats 3] [--scenarios gradient,info] [--device cpu|cuda] [--threads 1]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {"gradient": "table4.yaml", "info": "table4-info.yaml"}
PHASES = ("env", "act", "replay", "update", "eval", "io", "other")
BASELINE = "9d3f866"


class PhaseClock:
    """Exclusive seconds per phase: entering a phase pauses the one around it; inside a ``sealed`` phase
    nothing else is timed (it counts whole). ``now`` reads the clock (on a GPU: synchronise first)."""

    def __init__(self, sealed=("eval",), now=time.perf_counter):
        self.sealed, self.now = set(sealed), now
        self.seconds: dict[str, float] = defaultdict(float)
        self._stack: list[list] = []  # [name, start of its current stretch]

    def reset(self) -> None:
        self.seconds.clear()

    @contextlib.contextmanager
    def phase(self, name: str):
        if self._stack and self._stack[-1][0] in self.sealed:
            yield
            return
        now = self.now()
        if self._stack:
            self.seconds[self._stack[-1][0]] += now - self._stack[-1][1]
        self._stack.append([name, now])
        try:
            yield
        finally:
            now = self.now()
            done, since = self._stack.pop()
            self.seconds[done] += now - since
            if self._stack:
                self._stack[-1][1] = now


def wrap_baseline(clock: PhaseClock) -> None:
    """Time the phases of a trainer without :attr:`Trainer.clock` by wrapping the functions that make them."""
    from auvplan.agents import replay, runs, trainer
    from auvplan.env import fleet

    targets = [
        (fleet.FleetEnv, ("reset", "step", "action_mask"), "env"), (trainer.Trainer, ("_play",), "act"),
        (trainer._Recorder, ("step", "sequences"), "replay"), (replay.SequenceReplay, ("add", "sample"), "replay"),
        (trainer.Trainer, ("batch_tensors",), "replay"), (trainer.Trainer, ("update",), "update"),
        (trainer.Trainer, ("evaluate",), "eval"), (runs, ("_save",), "io"), (runs._TrainLog, ("append",), "io"),
    ]
    for owner, names, phase in targets:
        for name in names:
            setattr(owner, name, _timed(getattr(owner, name), clock, phase))


def _timed(fn, clock: PhaseClock, phase: str):
    def timed(*args, **kwargs):
        with clock.phase(phase):
            return fn(*args, **kwargs)

    return timed


def worker(args) -> None:
    """One run of the code on ``PYTHONPATH``; prints its figures as one JSON line."""
    import torch
    import yaml

    torch.set_num_threads(args.threads)
    from auvplan.agents import trainer
    from auvplan.steps import train  # run(field_path, scenario_path, run_dir, ...) in this checkout and the baselines alike

    def synchronised() -> float:
        torch.cuda.synchronize()
        return time.perf_counter()

    clock = PhaseClock(now=synchronised if args.device == "cuda" else time.perf_counter)
    built_in = hasattr(trainer.Trainer, "phase")
    if built_in:
        trainer.Trainer.clock = clock
    else:
        wrap_baseline(clock)
    code = Path(args.code)
    config = yaml.safe_load((code / "examples" / "train" / "cpu.yaml").read_text())
    with tempfile.TemporaryDirectory(dir=args.work) as tmp:
        n_envs = int(config["n_envs"])
        config.update(episodes=(args.warmup + args.rounds) * n_envs, max_minutes=None)
        config_path = Path(tmp) / "cpu.yaml"
        config_path.write_text(yaml.safe_dump(config))
        marks = {}

        def on_round(t, rows):
            if t.episodes == args.warmup * n_envs:
                clock.reset()
                marks.update(start=time.perf_counter(), cpu=time.process_time(), updates=t.updates, precision=t.precision)

        result = train.run(Path(args.field), code / "examples" / "scenarios" / SCENARIOS[args.scenario], Path(tmp) / "run",
                          config_path=config_path, seed=0, device=args.device, on_round=on_round)
        window, cpu = time.perf_counter() - marks["start"], time.process_time() - marks["cpu"]
    phases = {name: clock.seconds.get(name, 0.0) for name in PHASES[:-1]}
    phases["other"] = window - sum(phases.values())
    episodes, updates = args.rounds * n_envs, result.gradient_steps - marks["updates"]
    print(json.dumps({"window_s": window, "cpu_s": cpu, "episodes": episodes, "updates": updates, "phases": phases, "rounds": args.rounds,
                      "precision": marks["precision"], "timers": "built-in" if built_in else "wrapped"}))


def baseline_worktree(commit: str, folder: Path) -> Path:
    """``folder`` holding ``commit``, added as a detached worktree of this repository when missing."""
    full = subprocess.run(["git", "-C", ROOT, "rev-parse", commit], check=True, capture_output=True, text=True).stdout.strip()
    if not folder.exists():
        subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", folder, full], check=True, capture_output=True)
    head = subprocess.run(["git", "-C", folder, "rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    if head != full:
        raise SystemExit(f"{folder} is at {head[:10]}, not the baseline {commit}: give another --baseline-dir")
    return folder


def ocean_field(work: Path) -> Path:
    """``work/field.nc``: the synthetic ocean of seed 0, prepped with its ensemble (made once, with this checkout)."""
    field, ocean = work / "field.nc", work / "ocean"
    if not field.exists():
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        cli = [sys.executable, "-m", "auvplan"]
        subprocess.run([*cli, "synth", ocean, "--seed", "0", "--overwrite"], check=True, env=env, stdout=subprocess.DEVNULL)
        subprocess.run([*cli, "prep", ocean / "forecast.nc", "--currents", ocean / "currents.nc", "--ensemble", ocean / "ensemble.nc",
                        "-o", field, "--overwrite"], check=True, env=env, stdout=subprocess.DEVNULL)
    return field


def run_one(code: Path, scenario: str, field: Path, args) -> dict:
    env = {**os.environ, "PYTHONPATH": str(code), "OMP_NUM_THREADS": str(args.threads), "MKL_NUM_THREADS": str(args.threads)}
    command = [sys.executable, __file__, "--worker", "--code", code, "--scenario", scenario, "--field", field, "--work", args.work,
               "--rounds", str(args.rounds), "--warmup", str(args.warmup), "--device", args.device, "--threads", str(args.threads)]
    out = subprocess.run(list(map(str, command)), check=True, env=env, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def per_minute(run: dict, key: str, clock: str = "window_s") -> float:
    """``key`` (episodes, updates) per minute of wall time (``window_s``) or of the process's CPU time (``cpu_s``)."""
    return run[key] / run[clock] * 60.0


def report(results: dict, scenarios: list[str]) -> None:
    """The throughput table, the phase table and the paired ratios."""
    print("\n| sampling | code | episodes/min (median, best) | gradient steps/min (median, best) | episodes/CPU-min (median, best) "
          "| gradient steps/episode | precision |")
    print("|---|---|---|---|---|---|---|")
    for scenario in scenarios:
        for code in ("baseline", "new"):
            runs = results[scenario][code]
            cells = [[per_minute(r, key, clock) for r in runs] for key, clock in (("episodes", "window_s"), ("updates", "window_s"),
                                                                                 ("episodes", "cpu_s"))]
            print(f"| {scenario} | {code} | " + " | ".join(f"{statistics.median(c):.1f}, {max(c):.1f}" for c in cells)
                  + f" | {runs[0]['updates'] / runs[0]['episodes']:.2f} | {runs[0]['precision']} |")
    print("\nseconds per round by phase (median over repeats; % of the round):\n")
    print("| sampling | code | " + " | ".join(PHASES) + " | round |")
    print("|---|---|" + "---|" * (len(PHASES) + 1))
    for scenario in scenarios:
        for code in ("baseline", "new"):
            runs = results[scenario][code]
            per_round = {p: statistics.median(r["phases"][p] / r["rounds"] for r in runs) for p in PHASES}
            total = statistics.median(r["window_s"] / r["rounds"] for r in runs)
            cells = " | ".join(f"{per_round[p]:.2f} ({100 * per_round[p] / total:.0f} %)" for p in PHASES)
            print(f"| {scenario} | {code} | {cells} | {total:.2f} |")
    print()
    for scenario in scenarios:
        for clock, label in (("window_s", "minute"), ("cpu_s", "CPU-minute")):
            pairs = [per_minute(n, "episodes", clock) / per_minute(b, "episodes", clock)
                     for b, n in zip(results[scenario]["baseline"], results[scenario]["new"])]
            print(f"{scenario}: episodes per {label}, new / baseline: median {statistics.median(pairs):.2f}×, min {min(pairs):.2f}×, "
                  f"max {max(pairs):.2f}× (pairs: {', '.join(f'{p:.2f}' for p in pairs)})")


def bf16_line(device: str) -> str:
    import torch

    if device == "cuda":
        return f"device cuda ({torch.cuda.get_device_name()}), bf16 {'yes' if torch.cuda.is_bf16_supported() else 'no'}"
    amx = "amx_bf16" in Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else False
    fast = torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported()
    auto = "bfloat16" if fast else "float32"
    return f"device cpu, AMX-BF16 {'yes' if amx else 'no'}, oneDNN bf16 {'yes' if fast else 'no'} (cpu.yaml's precision: auto → {auto})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default="results/throughput")  # /results/ is git-ignored
    parser.add_argument("--baseline", default=BASELINE)
    parser.add_argument("--baseline-dir", type=Path, default=ROOT.parent / f"{ROOT.name}-base")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenarios", default="gradient,info")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--code", help=argparse.SUPPRESS)
    parser.add_argument("--scenario", help=argparse.SUPPRESS)
    parser.add_argument("--field", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return worker(args)
    work = Path(args.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    args.work = str(work)
    field, base = ocean_field(work), baseline_worktree(args.baseline, args.baseline_dir.resolve())
    scenarios = args.scenarios.split(",")
    print(f"throughput of cpu.yaml, Table 4's fleet: {args.rounds} rounds after {args.warmup} of warm-up, {args.repeats} repeats, "
          f"{args.threads} torch thread(s); baseline {args.baseline} in {base}, new {ROOT}; {bf16_line(args.device)}", flush=True)
    results = {s: {"baseline": [], "new": []} for s in scenarios}
    for repeat in range(args.repeats):
        order = [("baseline", base), ("new", ROOT)][:: 1 if repeat % 2 == 0 else -1]
        for scenario in scenarios:
            for name, code in order:
                run = run_one(code, scenario, field, args)
                results[scenario][name].append(run)
                print(f"repeat {repeat + 1} {scenario:8s} {name:8s}: {per_minute(run, 'episodes'):6.1f} episodes/min, "
                      f"{per_minute(run, 'updates'):6.1f} gradient steps/min ({run['timers']} timers; load {os.getloadavg()[0]:.1f})", flush=True)
    report(results, scenarios)


if __name__ == "__main__":
    if "--worker" in sys.argv:  # run by path with the code under test on PYTHONPATH: this folder must not shadow modules
        sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
    main()
