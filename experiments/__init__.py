"""Evaluation experiments: the scripts behind the published outcome numbers (docs/results.md).

Each module is run from the repository root as ``python -m experiments.NAME`` and prints its table; the
oceans, the fleet and the planning and scoring they share are in :mod:`experiments.common`, the
experiment-only planners (the oracle and the serial greedy on the full ensemble) in :mod:`experiments.oracle`.
Speed and memory benchmarks are in ``benchmarks/``.
"""
