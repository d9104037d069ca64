"""Training beside busy processes: episodes per minute of ``auvplan train`` with torch's default
threads (one per core: what ``train`` ran with before ``--threads``) and with the threads it now chooses itself, with
``--busy`` other busy processes (``python -c 'while True: pass'``, started and ended by this script) on the machine.

Each run is ``auvplan train`` of this checkout (cpu.yaml, table4-info.yaml, seed 0, ``--max-minutes --minutes``) in
a fresh process, timed from its train_log.csv (:mod:`benchmarks.train_speed`); the two kinds of run alternate.
Every figure is printed with the run's threads and precision (from run.json) and the load average
(``os.getloadavg``) at its end: the machine may be shared, so the load is also other users'.

    .venv/bin/python -m benchmarks.threads_under_load [--work results/throughput] [--busy 1,3] [--minutes 1.5] [--head 96]
"""

from __future__ import annotations

import argparse
import contextlib
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.throughput import ROOT, ocean_field
from benchmarks.train_speed import figures, line, load, train


@contextlib.contextmanager
def busy(n: int):
    """``n`` processes spinning on a core each until the block ends."""
    processes = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for process in processes:
            process.kill()
            process.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default="results/throughput")  # /results/ is git-ignored
    parser.add_argument("--busy", default="1,3", help="numbers of busy processes, comma-separated")
    parser.add_argument("--minutes", type=float, default=1.5, help="training minutes of each run")
    parser.add_argument("--head", type=int, default=16, help="episodes left out of the rate after them")
    args = parser.parse_args()
    from auvplan.agents.trainer import free_cores

    default = free_cores()[0]  # torch's default, one intra-op thread per core: what train used before --threads
    work = Path(args.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    field = ocean_field(work)
    print(f"auvplan train beside busy processes, cpu.yaml, table4-info.yaml, seed 0, {args.minutes} min of training a run; "
          f"torch's default {default} thread(s); {load()}", flush=True)
    kinds = [(f"before (--threads {default})", ["--threads", str(default)]), ("after (threads chosen)", [])]
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        for k, n in enumerate(int(b) for b in args.busy.split(",")):
            with busy(n):
                for i, (name, extra) in enumerate(kinds[:: 1 if k % 2 == 0 else -1]):
                    run_dir = Path(tmp) / f"busy{n}-{i}"
                    elapsed = train(ROOT, field, run_dir, ["--episodes", "100000", "--max-minutes", str(args.minutes), *extra])
                    print(line(f"{n} busy, {name}", figures(run_dir, elapsed, args.head), args.head), flush=True)


if __name__ == "__main__":
    main()
