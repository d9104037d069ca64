"""auvplan: adaptive observation planning for AUV fleets in the observe–assimilate cycle.

The Python API (:mod:`auvplan.api`: :func:`synth`, :func:`ensemble`, :func:`prepare`, :func:`plan`,
:func:`assimilate`, :func:`save`) is imported on first use, so that ``import auvplan`` and the command line start without xarray or torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs; at run time see __getattr__
    from auvplan.api import assimilate, ensemble, plan, prepare, save, synth

__all__ = ["__version__", "assimilate", "ensemble", "plan", "prepare", "save", "synth"]
_API = frozenset(__all__) - {"__version__"}


def __getattr__(name: str):
    """The API functions, imported from :mod:`auvplan.api`, and ``__version__``, read from the package's metadata,
    when first asked for (PEP 562)."""
    if name == "__version__":
        from auvplan.version import package_version

        return package_version()
    if name in _API:
        from auvplan import api

        return getattr(api, name)
    raise AttributeError(f"module 'auvplan' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public API only (not ``TYPE_CHECKING``, ``annotations`` or the module's machinery)."""
    return sorted(__all__)
