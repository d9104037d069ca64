"""auvplan: adaptive observation planning for AUV fleets in the observe–assimilate cycle."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("auvplan")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
