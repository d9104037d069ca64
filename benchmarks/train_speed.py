"""Training speed as ``auvplan train`` shows it: whole ``auvplan train`` runs of ``cpu.yaml``,
timed from their train_log.csv as a user would, for this checkout and a baseline commit.

Each run is ``python -m auvplan train`` in a fresh process (``PYTHONPATH`` = the code's folder, the code's own
``examples/train/cpu.yaml`` and ``table4-info.yaml``, seed 0, ``--episodes --episodes``, ``--threads --threads``) on
the synthetic ocean of benchmarks/throughput.py. From train_log.csv's ``wall_time`` (seconds of training, evaluations
included; what the progress bar's rate and ETA read): the time of the first ``--head`` episodes, the episodes per
minute after them, and the time of the whole run; beside them the process's own elapsed time (imports, loading and
the environment's set-up before the first round included). ``--cold`` runs each code once more with an empty numba
cache (``NUMBA_CACHE_DIR``: what the first ``train`` after an install or a change to the compiled code pays).

benchmarks/throughput.py times rounds 3–10 of warmed processes (the numba cache filled by its earlier runs, the
environment's information tables partly filled): this script times what it leaves out. The load average
(``os.getloadavg``) is printed beside every figure: the machine is shared.

    .venv/bin/python -m benchmarks.train_speed [--work results/throughput] [--baseline 36d9a0e] [--baseline-dir DIR]
        [--episodes 320] [--head 96] [--repeats 2] [--threads 1] [--cold]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.throughput import ROOT, baseline_worktree, ocean_field


def load() -> str:
    """The 1-, 5- and 15-minute load averages, as printed beside every figure."""
    return "load " + "/".join(f"{x:.1f}" for x in os.getloadavg())


def train(code: Path, field: Path, run_dir: Path, args: list[str], env: dict | None = None, scenario: str = "table4-info.yaml") -> float:
    """Run ``auvplan train`` of ``code`` (its own cpu.yaml and ``scenario``, seed 0) into ``run_dir``; its elapsed seconds."""
    command = [sys.executable, "-m", "auvplan", "-q", "train", "--field", field, "--scenario", code / "examples" / "scenarios" / scenario,
               "--config", code / "examples" / "train" / "cpu.yaml", "--seed", "0", "--device", "cpu", "-o", run_dir, *args]
    start = time.perf_counter()
    subprocess.run(list(map(str, command)), check=True, env={**os.environ, "PYTHONPATH": str(code), **(env or {})}, cwd=code,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def log_times(run_dir: Path) -> list[tuple[int, float]]:
    """``(episode, wall_time s)`` of every row of a run's train_log.csv."""
    with open(run_dir / "train_log.csv", newline="") as handle:
        return [(int(row["episode"]), float(row["wall_time"])) for row in csv.DictReader(handle)]


def at(times: list[tuple[int, float]], episode: int) -> float:
    """train_log.csv's wall time when ``episode`` ended (s)."""
    return next(wall for ep, wall in times if ep >= episode)


def figures(run_dir: Path, elapsed: float, head: int) -> dict:
    """What a user reads off one run: the first ``head`` episodes' seconds, the episodes per minute after them, the
    run's training seconds and episodes, the process's seconds, and the run's threads and precision (run.json)."""
    times = log_times(run_dir)
    episodes, total = times[-1]
    first = at(times, min(head, episodes))
    about = json.loads((run_dir / "run.json").read_text())
    after = (episodes - head) / (total - first) * 60.0 if episodes > head else math.nan
    return {"head_s": first, "after_per_min": after, "total_s": total, "episodes": episodes,
            "process_s": elapsed, "per_min": episodes / total * 60.0, "threads": about.get("threads", "default"),
            "precision": about.get("precision", "?"), "load": load()}


def line(name: str, f: dict, head: int) -> str:
    return (f"{name:26s}: first {head} episodes {f['head_s']:6.1f} s, then {f['after_per_min']:6.1f} episodes/min; "
            f"{f['episodes']} episodes {f['total_s']:6.1f} s of training ({f['per_min']:6.1f}/min), process {f['process_s']:6.1f} s; "
            f"threads {f['threads']}, {f['precision']}; {f['load']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default="results/throughput")  # /results/ is git-ignored
    parser.add_argument("--baseline", default="36d9a0e")
    parser.add_argument("--baseline-dir", type=Path, default=ROOT.parent / f"{ROOT.name}-base36")
    parser.add_argument("--episodes", type=int, default=320)
    parser.add_argument("--head", type=int, default=96)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--cold", action="store_true", help="also one run of each code with an empty numba cache")
    args = parser.parse_args()
    work = Path(args.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    field, base = ocean_field(work), baseline_worktree(args.baseline, args.baseline_dir.resolve())
    print(f"auvplan train, cpu.yaml, table4-info.yaml, seed 0, {args.episodes} episodes, {args.threads} torch thread(s) "
          f"(OMP_NUM_THREADS for the baseline); baseline {args.baseline} in {base}, new {ROOT}; {load()}", flush=True)
    threads = {"OMP_NUM_THREADS": str(args.threads), "MKL_NUM_THREADS": str(args.threads)}
    codes = [("baseline", base, ["--episodes", str(args.episodes)]),
             ("new", ROOT, ["--episodes", str(args.episodes), "--threads", str(args.threads)])]
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        runs = [(f"{name} {i + 1}", code, extra, {}) for i in range(args.repeats) for name, code, extra in codes[:: 1 if i % 2 == 0 else -1]]
        if args.cold:
            runs = [(f"{name} cold numba cache", code, extra, {"NUMBA_CACHE_DIR": str(Path(tmp) / f"numba-{name}")})
                    for name, code, extra in codes] + runs
        for k, (name, code, extra, env) in enumerate(runs):
            run_dir = Path(tmp) / f"run{k}"
            elapsed = train(code, field, run_dir, extra, {**threads, **env})
            print(line(name, figures(run_dir, elapsed, args.head), args.head), flush=True)


if __name__ == "__main__":
    main()
