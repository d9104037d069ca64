"""The recurrent cores of the table in :mod:`auvplan.agents.cores`.

Each maps ``(B, T, in_features)`` and a carried state to ``(B, T, hidden)`` and the new state,
unrolled from a zero state when the state is None. They subclass the torch modules directly,
so their weights keep the names checkpoints have always stored (``core.weight_ih_l0``, …).
"""

from __future__ import annotations

import torch
from torch import nn


class _Torch:
    """Batch-first torch recurrent layer with a zero initial state."""

    def __init__(self, in_features: int, hidden: int):
        super().__init__(in_features, hidden, batch_first=True)

    def initial_hidden(self, batch: int, device=None):
        return torch.zeros(1, batch, self.hidden_size, device=device)

    def forward(self, x: torch.Tensor, hidden=None):
        return super().forward(x, hidden if hidden is not None else self.initial_hidden(x.shape[0], x.device))


class GRUCore(_Torch, nn.GRU):
    """GE-D3QN's GRU."""


class RNNCore(_Torch, nn.RNN):
    """RE-D3QN's vanilla (tanh) RNN."""


class LSTMCore(_Torch, nn.LSTM):
    """LE-D3QN's LSTM; its state is ``(h, c)``."""

    def initial_hidden(self, batch: int, device=None):
        zeros = super().initial_hidden(batch, device)
        return zeros, zeros.clone()


class DenseCore(nn.Sequential):
    """D3QN: a dense layer of the same width, no state."""

    def __init__(self, in_features: int, hidden: int):
        super().__init__(nn.Linear(in_features, hidden), nn.ReLU())

    def initial_hidden(self, batch: int, device=None):
        return None

    def forward(self, x: torch.Tensor, hidden=None):
        return super().forward(x), None
