"""The table of recurrent cores: one line per agent (name → paper name, figure colour, builder).

Torch-free, so the report and the figures read it without importing torch. Adding a core is
one class (see :mod:`auvplan.agents.recurrent`) and one line of :data:`auvplan.choices.CORES`
(or, from the Python API, one :func:`register` call); networks, config checks, ``auvplan sweep``,
the report's tables and the figures all read this table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from auvplan import choices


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
        builder = choices.imported(self.builder) if isinstance(self.builder, str) else self.builder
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


for _name, (_paper_name, _colour, _builder) in choices.CORES.items():
    register(Core(_name, _paper_name, _colour, _builder))
