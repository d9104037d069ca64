"""Speed and memory benchmarks: each module prints its timings (``python -m benchmarks.NAME``); outcome experiments are in ``experiments/``."""
