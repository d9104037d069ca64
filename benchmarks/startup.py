"""The command line's start-up, ``auvplan --help`` against a bare ``import typer, rich``.

Both run as fresh processes, alternately (A B A B …), after a warm-up; the figure is the median
wall time of each and the median of the pairwise ratios. Target: ≤ 2×.

    .venv/bin/python -m benchmarks.startup [--runs 20]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

HELP = [sys.executable, "-m", "auvplan", "--help"]
BARE = [sys.executable, "-c", "import typer, rich"]


def wall(command: list[str]) -> float:
    tic = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - tic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    runs = parser.parse_args().runs
    wall(HELP), wall(BARE)  # warm-up: the file cache, numba's and Python's bytecode caches
    pairs = [(wall(HELP), wall(BARE)) for _ in range(runs)]
    helps, bares = zip(*pairs)
    ratio = statistics.median(h / b for h, b in pairs)
    print(f"auvplan --help      : median {statistics.median(helps) * 1e3:6.1f} ms (min {min(helps) * 1e3:.1f}) over {runs} runs")
    print(f"import typer, rich  : median {statistics.median(bares) * 1e3:6.1f} ms (min {min(bares) * 1e3:.1f})")
    print(f"ratio (median of pairs): {ratio:.2f}x  (target <= 2x)")
    loaded = subprocess.run([sys.executable, "-c", "import sys\nimport auvplan.cli\nprint(sorted(m for m in ('numpy', 'xarray', 'torch', 'numba') "
                             "if m in sys.modules))"], capture_output=True, text=True, check=True).stdout.strip()
    print(f"heavy modules imported by the command line: {loaded}")


if __name__ == "__main__":
    main()
