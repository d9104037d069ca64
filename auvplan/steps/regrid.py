"""``auvplan regrid``: a file on a curvilinear grid (ROMS, NEMO native) → the same variables on a regular lon/lat grid."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from auvplan import files
from auvplan.contracts import CONVENTIONS
from auvplan.errors import ConfigError
from auvplan.ocean import curvilinear, ingest


def run(source: Path, output: Path, *, resolution: float | None = None, overwrite: bool = False) -> xr.Dataset:
    """Regrid ``source`` (:func:`auvplan.ocean.curvilinear.regular`) and write ``output`` atomically; return it."""
    if resolution is not None and not resolution > 0:
        raise ConfigError(f"--resolution: must be positive (degrees of latitude), got {resolution}")
    with files.claim([Path(output)], {"source": Path(source)}, overwrite):
        ds = ingest.open_dataset(source)
        regridded = curvilinear.regular(ds, str(source), resolution)
        regridded.attrs.update(Conventions=CONVENTIONS, title=f"{ds.attrs.get('title', Path(source).name)} (regridded by auvplan)")
        regridded.attrs.update(files.provenance("regrid", {"resolution": resolution}, {"source": Path(source)}))
        files.write_netcdf(regridded, Path(output))
    return regridded
