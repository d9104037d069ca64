"""Compact replay of whole AUV episodes: positions and actions, never the global field.

One item is one AUV's episode: the observations o_0 … o_T are rebuilt at sampling time from
the stored frame index, position, heading and pitch (the local patch is re-cut from the
field held by the environment), so a transition costs about 30 bytes instead of a copy of a
32 × 51 × 51 field. Sequences are stored and sampled whole, so sampling never crosses an
episode boundary; recurrent cores are unrolled over them from a zero state.
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import numpy as np
import torch

log = logging.getLogger(__name__)

FIELDS = {
    "frames": np.uint8,  # (T+1,) frame index of each observation
    "pos": np.float32,  # (T+1, 3) grid-index position
    "heading": np.float32,  # (T+1,) radians
    "pitch": np.float32,  # (T+1,) radians
    "actions": np.uint8,  # (T,)
    "rewards": np.float32,  # (T,)
    "dones": np.bool_,  # (T,)
    "masks": np.uint8,  # (T+1, 11) allowed actions of each observation, bit-packed (all zero: not recorded)
}
MASK_BYTES = 11  # ceil(81 / 8)


class SequenceBatch(NamedTuple):
    """A minibatch of ``B`` whole sequences (numpy arrays, leading dim ``B``)."""

    frames: np.ndarray
    pos: np.ndarray
    heading: np.ndarray
    pitch: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    masks: np.ndarray | None = None  # (B, T+1, 11) bit-packed allowed actions


class SequenceReplay:
    """Ring buffer of episodes of ``steps`` moves, with its own generator.

    Parameters
    ----------
    capacity
        Transitions to hold (rounded down to whole episodes).
    steps
        Moves per episode (T).
    seed
        Seed of the sampling generator.
    """

    def __init__(self, capacity: int, steps: int, seed: int | None = None):
        self.steps = steps
        self.n_sequences = max(1, capacity // steps)
        shapes = {"frames": (steps + 1,), "pos": (steps + 1, 3), "heading": (steps + 1,), "pitch": (steps + 1,), "masks": (steps + 1, MASK_BYTES)}
        self.data = {name: np.zeros((self.n_sequences,) + shapes.get(name, (steps,)), dtype) for name, dtype in FIELDS.items()}
        self.size, self.cursor = 0, 0
        self.rng = np.random.default_rng(seed)
        log.debug("replay: %d sequences, %.1f MiB", self.n_sequences, self.nbytes / 2**20)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.data.values())

    @property
    def bytes_per_transition(self) -> float:
        return self.nbytes / (self.n_sequences * self.steps)

    def __len__(self) -> int:
        return self.size

    def add(self, **episodes: np.ndarray) -> None:
        """Append ``N`` sequences (keyword per field, leading dim ``N``; ``masks`` optional), overwriting the oldest."""
        n = len(episodes["actions"])
        slots = (self.cursor + np.arange(n)) % self.n_sequences
        for name in FIELDS:
            self.data[name][slots] = episodes.get(name, 0)
        self.cursor = int((self.cursor + n) % self.n_sequences)
        self.size = int(min(self.size + n, self.n_sequences))

    def sample(self, batch_size: int) -> SequenceBatch:
        """``batch_size`` whole sequences drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("replay is empty")
        index = self.rng.integers(0, self.size, batch_size)
        return SequenceBatch(**{name: self.data[name][index] for name in FIELDS})

    def state_dict(self) -> dict:
        """Filled contents (as tensors), cursor and generator state: enough to resume exactly."""
        return {
            "size": self.size,
            "cursor": self.cursor,
            "rng": self.rng.bit_generator.state,
            "data": {name: torch.from_numpy(array[: self.size].copy()) for name, array in self.data.items()},
        }

    def load_state_dict(self, state: dict) -> None:
        self.size, self.cursor = int(state["size"]), int(state["cursor"])
        self.rng.bit_generator.state = state["rng"]
        for name, tensor in state["data"].items():
            self.data[name][: self.size] = tensor.numpy()
