"""Replay memory per transition and for 1e6 transitions at paper size.

    .venv/bin/python benchmarks/replay.py

Target: ≤ 256 MiB for 1e6 transitions (storing the global field instead would take hundreds of GiB).
"""

from __future__ import annotations

from auvplan.agents.replay import SequenceReplay
from auvplan.env.observation import GLOBAL_CHANNELS

CAPACITY, STEPS = 1_000_000, 20
PAPER_GLOBAL = (len(GLOBAL_CHANNELS), 32, 51, 51)


def main() -> None:
    replay = SequenceReplay(CAPACITY, STEPS)
    field_bytes = 4
    for size in PAPER_GLOBAL:
        field_bytes *= size
    naive = CAPACITY * 2 * field_bytes  # s and s' each with a float32 copy of the global input
    print(
        f"replay: {replay.bytes_per_transition:.1f} bytes per transition; {CAPACITY:,} transitions: "
        f"{replay.nbytes / 2**20:.1f} MiB (target ≤ 256 MiB)"
    )
    print(f"storing the float32 global input {PAPER_GLOBAL} with each transition instead: {naive / 2 / 2**30:,.0f} GiB "
          f"(s only), {naive / 2**30:,.0f} GiB (s and s')")


if __name__ == "__main__":
    main()
