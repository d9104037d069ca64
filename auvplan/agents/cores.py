"""The table of recurrent cores: one line per agent (name → paper name, figure colour, builder).

Torch-free, so the report and the figures read it without importing torch. Adding a core is
one class (see :mod:`auvplan.agents.recurrent`) and one :func:`register` call; networks,
config checks, ``auvplan sweep``, the report's tables and the figures all read this table.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Core:
    """One agent's recurrent core.

    Attributes
    ----------
    name
        The ``--agent`` / ``network.core`` value.
    paper_name
        The agent's name in tables and figures (e.g. GE-D3QN).
    colour
        Its colour in figures (any matplotlib colour).
    builder
        ``callable(in_features, hidden) -> nn.Module``, or its ``"module:attribute"`` path (imported on
        first use). The module maps ``(B, T, in_features)`` and a state to ``(B, T, hidden)`` and a
        state, and has ``initial_hidden(batch, device)`` (None for a stateless core).
    """

    name: str
    paper_name: str
    colour: str
    builder: str | Callable

    def build(self, in_features: int, hidden: int):
        builder = self.builder
        if isinstance(builder, str):
            module, _, attribute = builder.partition(":")
            builder = getattr(importlib.import_module(module), attribute)
        return builder(in_features, hidden)


CORES: dict[str, Core] = {}


def register(core: Core) -> Core:
    """Add (or replace) a core in the table."""
    CORES[core.name] = core
    return core


def paper_names() -> tuple[str, ...]:
    """The paper names of every registered core, in table order."""
    return tuple(core.paper_name for core in CORES.values())


def paper_name(core: str) -> str:
    return CORES[core].paper_name


register(Core("gru", "GE-D3QN", "#d62728", "auvplan.agents.recurrent:GRUCore"))
register(Core("lstm", "LE-D3QN", "#1f77b4", "auvplan.agents.recurrent:LSTMCore"))
register(Core("rnn", "RE-D3QN", "#2ca02c", "auvplan.agents.recurrent:RNNCore"))
register(Core("none", "D3QN", "#9467bd", "auvplan.agents.recurrent:DenseCore"))
