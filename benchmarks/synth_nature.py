"""Synth of the default ocean in both natures: the fraternal world's time as a ratio of the identical world's.

Runs ``auvplan synth`` (the step, files written) of the default ocean for each nature in turn,
``--repeats`` pairs in one process (after a warm-up of the compiled kernels), and prints each
time, the median ratio fraternal / identical and the peak memory. Target: the ratio ≤ 2.

    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.synth_nature --repeats 2
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from auvplan.ocean.synth import SynthConfig
from auvplan.steps import synth


def timed(folder: Path, nature: str, seed: int) -> float:
    tic = time.perf_counter()
    synth.run(folder / nature, SynthConfig(seed=seed, nature=nature), overwrite=True)
    return time.perf_counter() - tic


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    print(f"float64 numpy (synth has no precision setting); load average {os.getloadavg()[0]:.1f}")
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        timed(Path(tmp) / "warm", "identical", 0)
        for repeat in range(args.repeats):
            identical, fraternal = timed(Path(tmp), "identical", repeat), timed(Path(tmp), "fraternal", repeat)
            ratios.append(fraternal / identical)
            print(f"seed {repeat}: identical {identical:.1f} s, fraternal {fraternal:.1f} s, ratio {ratios[-1]:.2f}", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"median ratio fraternal / identical: {statistics.median(ratios):.2f} (target ≤ 2); peak memory {peak:.2f} GB; "
          f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
