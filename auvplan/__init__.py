"""auvplan: adaptive observation planning for AUV fleets in the observe–assimilate cycle.

The Python API (:mod:`auvplan.api`: :func:`synth`, :func:`prepare`, :func:`plan`, :func:`assimilate`)
is imported on first use, so that ``import auvplan`` and the command line start without xarray or torch.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

try:
    __version__ = version("auvplan")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs; at run time see __getattr__
    from auvplan.api import assimilate, plan, prepare, synth

__all__ = ["__version__", "assimilate", "plan", "prepare", "synth"]
_API = frozenset(__all__) - {"__version__"}


def __getattr__(name: str):
    """The API functions, imported from :mod:`auvplan.api` when first asked for (PEP 562)."""
    if name in _API:
        from auvplan import api

        return getattr(api, name)
    raise AttributeError(f"module 'auvplan' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
