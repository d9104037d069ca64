"""Read CF-style ocean files and normalise them to canonical ``(time, depth, lat, lon)`` arrays.

Variables are found by CF ``standard_name`` first, then by the common names of POM, CMEMS and
HYCOM output. Packed integers and ``_FillValue`` are decoded by xarray; on top of that this
module decodes the land sentinel (the paper's −10), descending latitude, 0–360 longitude
(to −180…180, unless that would split a region crossing 180°, which stays 0–360 and
contiguous), depth given positive up, and temperature in kelvin. Every failure is an :class:`InputError`
naming the file and the variable.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import logging
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.contracts import TEMP_RANGE, check_temperature_range
from auvplan.errors import InputError, brief, first_line
from auvplan.geo import wrap_longitude
from auvplan.ocean import curvilinear
from auvplan.parallel import compute

log = logging.getLogger(__name__)

CANONICAL_DIMS = ("time", "depth", "lat", "lon")

STANDARD_NAMES = {
    "temp": (
        "sea_water_temperature",
        "sea_water_potential_temperature",
        "sea_water_conservative_temperature",
    ),
    "u": ("eastward_sea_water_velocity", "sea_water_x_velocity"),
    "v": ("northward_sea_water_velocity", "sea_water_y_velocity"),
}
COMMON_NAMES = {
    "temp": ("t", "temp", "temperature", "thetao", "water_temp", "votemper", "pottmp", "theta"),
    "u": ("u", "uo", "water_u", "uvel", "vozocrtx"),
    "v": ("v", "vo", "water_v", "vvel", "vomecrty"),
}
# the temperature a model's variable of this name holds when it has no standard_name: potential in CMEMS (thetao),
# NEMO (votemper), NCEP GODAS (pottmp), MITgcm (theta) and POM (t); in situ in HYCOM (water_temp); else CF's generic
# sea_water_temperature
COMMON_TEMPERATURE_KINDS = dict.fromkeys(("thetao", "votemper", "pottmp", "theta", "t"), "sea_water_potential_temperature") | {
    "water_temp": "sea_water_temperature"}
_AXIS_NAMES = {
    "lon": ("lon", "longitude", "nav_lon", "x_lon"),
    "lat": ("lat", "latitude", "nav_lat", "y_lat"),
    "depth": ("depth", "z", "lev", "level", "deptht", "depthu", "depthv", "zlev", "sigma"),  # sigma: found, then refused
    "time": ("time", "t", "time_counter", "ocean_time", "mt"),
}
_AXIS_STANDARD_NAMES = {
    "lon": ("longitude", "grid_longitude"),
    "lat": ("latitude", "grid_latitude"),
    "depth": ("depth", "ocean_sigma_coordinate", "height"),
    "time": ("time",),
}
_AXIS_LETTERS = {"lon": "X", "lat": "Y", "depth": "Z", "time": "T"}
# CF parametric (terrain-following) vertical coordinates: levels that are not depths in metres
PARAMETRIC_VERTICAL = ("ocean_sigma_coordinate", "ocean_s_coordinate", "ocean_s_coordinate_g1", "ocean_s_coordinate_g2",
                       "ocean_sigma_z_coordinate", "ocean_double_sigma_coordinate")
EVEN_SPACING = 0.01  # lon/lat steps may differ from their mean by this fraction (float rounding of a regular grid)
_KELVIN_UNITS = ("k", "kelvin", "degk", "deg_k")


def open_dataset(path: str | Path, chunks: dict | None = None, check_size: bool = True) -> xr.Dataset:
    """Open a NetCDF file with CF decoding, times decoded separately (see :func:`decode_time`).

    ``chunks`` gives dask-backed variables: ``{}`` in the file's own netCDF-4 chunks (so each
    stored chunk is read once), or blocks of ``{"time": 1, "lat": 48, …}`` by canonical axis
    (each task then reads its own hyperslab); None reads eagerly. The metadata is checked first
    (:func:`check_metadata`) and, with ``check_size``, what the variables declare against the
    file's size (:func:`check_declared_size`), before any value is read.

    Raises
    ------
    InputError
        If the file is missing, is not a NetCDF file xarray can read, has malformed metadata or
        declares far more values than it can hold.
    """
    path = _existing(path)
    engine = _engine(path)
    meta = _opened(path, lambda: xr.open_dataset(path, decode_times=False, mask_and_scale=False, engine=engine))
    with meta:
        check_metadata(meta, path)
        if check_size:
            check_declared_size(meta, path)
        dims = None if chunks is None else _file_chunks(meta, chunks)
    with _blocks_below_stored_chunks():
        ds = _opened(path, lambda: xr.open_dataset(path, decode_times=False, chunks=dims, engine=engine))
    return decode_time(ds, path)


def _opened(path: Path, how) -> xr.Dataset:
    try:
        return how()
    except Exception as err:  # xarray raises ValueError/OSError/KeyError depending on backend
        kind = "Zarr store" if is_zarr(path) else "NetCDF file"
        raise InputError(f"{path}: not a readable {kind} ({type(err).__name__})") from err


# what a Zarr store's folder holds at its top: v2 (consolidated or not) or v3 metadata
_ZARR_METADATA = (".zmetadata", ".zgroup", ".zattrs", "zarr.json")


def is_zarr(path: Path) -> bool:
    """Whether ``path`` is a Zarr store: a folder named ``*.zarr`` or holding Zarr metadata."""
    return path.is_dir() and (path.suffix.lower() == ".zarr" or any((path / name).is_file() for name in _ZARR_METADATA))


def _engine(path: Path) -> str | None:
    """xarray's engine for ``path``: ``"zarr"`` for a Zarr store (which needs the zarr package: the ``zarr`` extra), else
    None (NetCDF, xarray's choice)."""
    if not is_zarr(path):
        return None
    try:
        import zarr  # noqa: F401 - xarray's zarr engine needs it
    except ImportError:
        raise InputError(f"{path}: is a Zarr store, and reading one needs the zarr package: pip install 'auvplan[zarr]'") from None
    return "zarr"


def _stored_bytes(path: Path) -> int:
    """Bytes ``path`` holds on disk: a file's size, or the sizes of every file in a (Zarr) folder."""
    if not path.is_dir():
        return path.stat().st_size
    return sum(entry.stat().st_size for entry in path.rglob("*") if entry.is_file())


# attributes CF decodes as numbers; text there fails deep inside xarray
NUMERIC_ATTRIBUTES = ("scale_factor", "add_offset", "_FillValue", "missing_value", "valid_min", "valid_max", "valid_range")
# a file may declare at most this many bytes of values per byte it holds (netCDF-4 chunks never written read as fill)
MAX_EXPANSION, DECLARED_FLOOR = 20, 32 << 20


def check_metadata(ds: xr.Dataset, path: str | Path) -> None:
    """Refuse metadata of the wrong type before anything is decoded: a packing or range attribute that is not
    a number, a ``scale_factor`` of 0 or not finite (every value would decode to ``add_offset``), and a
    coordinate axis (lon, lat, depth, time) that holds text instead of numbers."""
    for name, var in ds.variables.items():
        if var.dtype.kind in "biufc":
            for key in NUMERIC_ATTRIBUTES:
                value = var.attrs.get(key, var.encoding.get(key))
                if value is not None and np.asarray(value).dtype.kind not in "biuf":
                    raise InputError(f"{path}: '{name}' attribute {key} is {brief(np.asarray(value).tolist())}, not a number")
            scale = var.attrs.get("scale_factor", var.encoding.get("scale_factor"))
            if scale is not None and not np.all(np.isfinite(scale) & (np.asarray(scale) != 0)):
                raise InputError(f"{path}: '{name}' has scale_factor {brief(np.asarray(scale).tolist())}: every value would decode to add_offset; "
                                 "the packing is damaged")
        axis = (name in ds.dims and _axis_role(ds, str(name)) is not None) or " since " in str(var.attrs.get("units", ""))
        if axis and var.dtype.kind not in "iufMm":
            raise InputError(f"{path}: coordinate '{name}' holds {var.dtype} values, expected numbers")


def check_declared_size(ds: xr.Dataset, path: Path) -> None:
    """Refuse a file whose variables declare more than :data:`MAX_EXPANSION` times its size in values (and more
    than :data:`DECLARED_FLOOR`): such a file is mostly chunks that were never written, and reading it would
    cost memory out of all proportion to what it holds. ``ds`` is the file opened without decoding."""
    size = _stored_bytes(path)
    declared = sum(var.size * var.dtype.itemsize for var in ds.variables.values())
    if declared > max(DECLARED_FLOOR, MAX_EXPANSION * size):
        biggest = max(ds.variables, key=lambda name: ds[name].size * ds[name].dtype.itemsize)
        raise InputError(f"{path}: declares {declared / 2**20:,.0f} MiB of values ('{biggest}' {tuple(ds[biggest].shape)}) in a file "
                         f"of {size / 2**20:,.2f} MiB, more than {MAX_EXPANSION}× what it holds: its chunks were never written "
                         "(an empty or truncated file?)")


def open_many(paths: list[Path], chunks: dict | None = None) -> xr.Dataset:
    """One dataset of several files that split the time axis (``xr.open_mfdataset``), or of one file.

    Each file's times are decoded on their own first, so files may use different time units;
    ``chunks`` as in :func:`open_dataset`.
    """
    if len(paths) == 1:
        return open_dataset(paths[0], chunks)
    paths = [_existing(path) for path in paths]
    engines = {path: _engine(path) for path in paths}
    if len(set(engines.values())) > 1:
        raise InputError(f"{paths[0]} … {paths[-1].name}: mixes Zarr stores and NetCDF files; give files of one kind")
    engine = engines[paths[0]]
    for path in paths:
        with _opened(path, lambda: xr.open_dataset(path, decode_times=False, mask_and_scale=False, engine=engine)) as meta:  # noqa: B023
            check_metadata(meta, path)
            check_declared_size(meta, path)
    try:
        with xr.open_dataset(paths[0], decode_times=False, engine=engine) as meta:
            dims = None if chunks is None else _file_chunks(meta, chunks)
        with _blocks_below_stored_chunks():
            return xr.open_mfdataset(
                paths, decode_times=False, preprocess=lambda ds: decode_time(ds, Path(ds.encoding["source"])),
                combine="by_coords", data_vars="minimal", coords="minimal", compat="override", chunks=dims, engine=engine,
            )
    except InputError:
        raise
    except Exception as err:
        raise InputError(f"{paths[0]} … {paths[-1].name}: cannot combine the {len(paths)} files along time ({first_line(err)})") from err


@contextlib.contextmanager
def _blocks_below_stored_chunks():
    """Silence xarray's advice against blocks smaller than the stored chunks: they are the point
    (each task reads its own hyperslab, and memory per task stays a block)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "The specified chunks separate the stored chunks")
        yield


def _file_chunks(ds: xr.Dataset, chunks: dict) -> dict:
    """Canonical-axis chunks (``{"lat": 48}``) as chunks of the file's own dimension names."""
    return {dim: chunks[role] for dim in ds.dims if (role := _axis_role(ds, str(dim))) in chunks}


@contextlib.contextmanager
def read_errors(path: str | Path):
    """The one reader wrapper: a read of ``path`` that fails in the block (an I/O error, a damaged HDF chunk, a file
    another program is writing in place; OSError, or netCDF4's RuntimeError "NetCDF: …") is the input's one-line
    :class:`InputError`. Files open lazily, so the failure comes where the values are first used."""
    try:
        yield
    except OSError as err:
        raise InputError(f"{path}: cannot be read ({err.strerror or first_line(err)}); the file is damaged, or another "
                         "program is writing it") from err
    except RuntimeError as err:
        if not _is_read_error(err):
            raise
        raise InputError(f"{path}: cannot be read ({first_line(err)}); the file is damaged, or another program is writing it") from err


def _is_read_error(err: RuntimeError) -> bool:
    """Whether a RuntimeError is the NetCDF/HDF library's failure to read (not a bug of auvplan's)."""
    text = str(err)
    return text.startswith("NetCDF:") or "HDF" in text


def reads(function):
    """Decorator: a failed read inside ``function`` is :func:`read_errors` of its ``path`` argument (a file, or a role)."""
    signature = inspect.signature(function)

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with read_errors(signature.bind_partial(*args, **kwargs).arguments.get("path", "input")):
            return function(*args, **kwargs)

    return wrapper


def _existing(path: str | Path) -> Path:
    path = Path(path)
    try:
        path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as err:  # a name too long, a loop of links, no permission
        raise InputError(f"{str(path)[:120]}: cannot be read ({err.strerror or first_line(err)})") from None
    if path.is_dir() and not is_zarr(path):
        raise InputError(f"{path}: is a folder, expected a NetCDF file (or a Zarr store)")
    if (kind := files.special_kind(path)) is not None:  # reading a FIFO would wait for ever
        raise InputError(f"{path}: is {kind}, not a regular file; give a NetCDF file")
    return path


def decode_time(ds: xr.Dataset, path: Path) -> xr.Dataset:
    """Decode the CF times of ``ds``, and only those, warning about (and keeping) stamps outside the declared valid range.

    A time is a variable with units ``"<unit> since <date>"`` that is a time axis
    (:func:`_is_time_variable`) or a dimension's own coordinate; other variables keep their
    numbers, so that HYCOM's ``tau`` (``"hours since analysis"``, the forecast hour) or a
    timedelta in a file does not stop the read. A time that cannot be decoded is an
    :class:`InputError` naming the file, the variable, its units and its calendar.

    A time stamp beyond its own ``valid_max`` is a known quirk of CMEMS subsets: the attribute
    is copied from the single-record source file and does not describe the subset. A coordinate
    cannot be "missing", so the stamps are used as stored and the user is told. Malformed metadata
    (:func:`check_metadata`) is refused first.
    """
    check_metadata(ds, path)
    times = [str(name) for name, var in ds.variables.items() if _is_time_variable(str(name), var) or name in ds.dims and _has_time_units(var)]
    if not times:
        return ds
    ds = ds.copy()
    for name in times:
        var = ds.variables[name].copy(deep=False)
        var.attrs = dict(var.attrs)
        _warn_outside_valid_range(var, name, path)
        ds[name] = _decoded_time(var, name, path)
    return ds


def _is_time_variable(name: str, var: xr.Variable) -> bool:
    """A time axis by its metadata: CF time units and a ``standard_name`` of time, an ``axis`` of T or a time axis's name."""
    return _has_time_units(var) and (
        var.attrs.get("standard_name") == "time" or var.attrs.get("axis") == "T" or name in _AXIS_NAMES["time"]
    )


def _has_time_units(var: xr.Variable) -> bool:
    return " since " in str(var.attrs.get("units", ""))


def _warn_outside_valid_range(var: xr.Variable, name: str, path: Path) -> None:
    """Warn about stamps of time ``var`` outside its ``valid_min``/``valid_max``, and drop those attributes (in place)."""
    lo, hi = var.attrs.get("valid_min"), var.attrs.get("valid_max")
    values = np.asarray(var.values, dtype=float)
    outside = np.zeros(values.shape, bool)
    if lo is not None:
        outside |= values < float(lo)
    if hi is not None:
        outside |= values > float(hi)
    if outside.any():
        log.warning(
            "%s: %d of %d '%s' stamps lie outside the variable's valid_min/valid_max "
            "(%s..%s); used as stored (such ranges are often copied from a source file)",
            path, int(outside.sum()), values.size, name, lo, hi,
        )
    for key in ("valid_min", "valid_max", "valid_range"):
        var.attrs.pop(key, None)


def _decoded_time(var: xr.Variable, name: str, path: Path) -> xr.Variable:
    """Time ``var`` decoded to datetimes (read now, so that a bad stamp fails here), or an InputError naming it."""
    units, calendar = var.attrs.get("units"), var.attrs.get("calendar", "standard")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. "unable to decode ... into pandas; using cftime": the message below says it all
            return xr.coders.CFDatetimeCoder().decode(var, name=name).load()
    except Exception as err:  # xarray raises ValueError, OverflowError or OutOfBoundsDatetime
        reason = first_line(err, 400).split(". Try opening")[0]  # (xarray's advice names its own options, not auvplan's)
        reason = reason if len(reason) <= 160 else reason[:159] + "…"
        raise InputError(f"{path}: time variable '{name}' (units {units!r}, calendar {calendar!r}) cannot be decoded: {reason}") from err


def find_variable(ds: xr.Dataset, kind: str, path: Path, required: bool = True) -> str | None:
    """Name of the data variable holding ``kind`` (``"temp"``, ``"u"`` or ``"v"``).

    Looks for a CF ``standard_name`` first, then a common model name (case-insensitive).
    """
    data_vars = [name for name in ds.data_vars if ds[name].ndim >= 2]
    for name in data_vars:
        if ds[name].attrs.get("standard_name") in STANDARD_NAMES[kind]:
            return str(name)
    lowered = {str(name).lower(): str(name) for name in data_vars}
    for common in COMMON_NAMES[kind]:
        if common in lowered:
            return lowered[common]
    if required:
        wanted = ", ".join(STANDARD_NAMES[kind] + COMMON_NAMES[kind])
        raise InputError(f"{path}: no {_KIND_WORDS[kind]} variable (looked for {wanted})")
    return None


_KIND_WORDS = {"temp": "temperature", "u": "eastward velocity", "v": "northward velocity"}


def _axis_role(ds: xr.Dataset, dim: str) -> str | None:
    """Which of lon/lat/depth/time a dimension is, from its coordinate's metadata or name."""
    coord = ds[dim] if dim in ds.variables else None
    attrs = coord.attrs if coord is not None else {}
    for role in CANONICAL_DIMS:
        if attrs.get("standard_name") in _AXIS_STANDARD_NAMES[role]:
            return role
    units = str(attrs.get("units", "")).lower()
    if units in ("degrees_east", "degree_east", "degrees_e"):
        return "lon"
    if units in ("degrees_north", "degree_north", "degrees_n"):
        return "lat"
    if coord is not None and np.issubdtype(coord.dtype, np.datetime64):
        return "time"
    for role in CANONICAL_DIMS:
        if attrs.get("axis") == _AXIS_LETTERS[role] and role != "lon" and role != "lat":
            return role
    for role in CANONICAL_DIMS:
        if dim.lower() in _AXIS_NAMES[role]:
            return role
    return None


def canonical(ds: xr.Dataset, name: str, path: Path, min_frames: int = 2) -> xr.DataArray:
    """Return variable ``name`` as float64 ``(time, depth, lat, lon)`` on ascending coordinates
    (dask-backed, unloaded, when the dataset is); ``min_frames``: the fewest time frames accepted.
    A variable on a curvilinear grid (2-D latitude/longitude) is first regridded to a regular one
    (:func:`auvplan.ocean.curvilinear.regular`).

    Raises
    ------
    InputError
        No longitude/latitude, missing or single time frame, missing depth, unexpected dimensions,
        non-monotonic or duplicate coordinates, undecodable time.
    """
    da = ds[name]
    if da.dtype.kind not in "iuf":
        raise InputError(f"{path}: '{name}' holds {da.dtype} values, expected numbers")
    roles = {dim: _axis_role(ds, str(dim)) for dim in da.dims}
    if not {"lon", "lat"} <= set(roles.values()) and curvilinear.horizontal_coordinates(ds) is not None:
        log.info("%s: '%s' is on a curvilinear grid: regridded to a regular lon/lat grid (auvplan.ocean.curvilinear)", path, name)
        ds = curvilinear.regular(ds, str(path))
        da = ds[name]
        roles = {dim: _axis_role(ds, str(dim)) for dim in da.dims}
    _check_rectilinear(ds, da, roles, name, path)
    if "time" not in roles.values():
        if any(_axis_role(ds, str(c)) == "time" and ds[c].ndim == 0 for c in ds.coords) or "time" in ds.variables:
            raise InputError(f"{path}: '{name}' has a single time frame; at least 2 frames are needed")
        raise InputError(f"{path}: '{name}' has no time dimension")
    time_dim = next(dim for dim, role in roles.items() if role == "time")
    if da.sizes[time_dim] < min_frames:
        raise InputError(f"{path}: '{name}' has a single time frame; at least {min_frames} frames are needed")
    if "depth" not in roles.values():
        raise InputError(f"{path}: '{name}' has no depth dimension (a 3-D field is needed)")
    extra = [d for d, r in roles.items() if r is None or list(roles.values()).count(r) > 1]
    for dim in extra:
        if da.sizes[dim] != 1:
            raise InputError(f"{path}: '{name}' has an unexpected dimension '{dim}' of size {da.sizes[dim]}")
        da = da.isel({dim: 0}, drop=True)
        roles.pop(dim)
    da = da.rename({dim: role for dim, role in roles.items()}).transpose(*CANONICAL_DIMS)
    da = da.reset_coords(drop=True)
    coords = {role: _coordinate(ds, dim, role, name, path) for dim, role in roles.items()}
    da = xr.DataArray(da.data.astype(np.float64, copy=False), dims=CANONICAL_DIMS, coords=coords, attrs=da.attrs)
    return da.sortby(["lat", "lon", "depth", "time"])


def _check_rectilinear(ds: xr.Dataset, da: xr.DataArray, roles: dict, name: str, path: Path) -> None:
    if "lon" in roles.values() and "lat" in roles.values():
        return
    two_d = [c for c in ds.variables if ds[c].ndim == 2 and _axis_role(ds, str(c)) in ("lon", "lat")]
    if two_d:
        raise InputError(
            f"{path}: '{name}' is on a curvilinear grid (2-D {', '.join(map(str, two_d))}); regrid it to a "
            "regular lon/lat grid first, e.g. `cdo remapbil,r360x180 in.nc out.nc` or xESMF"
        )
    raise InputError(f"{path}: '{name}' has no longitude/latitude dimensions (dims {tuple(da.dims)})")


def _coordinate(ds: xr.Dataset, dim: str, role: str, name: str, path: Path) -> np.ndarray:
    """Validated, normalised coordinate values for one axis (unsorted; caller sorts)."""
    if dim not in ds.variables:
        raise InputError(f"{path}: '{name}' dimension '{dim}' has no coordinate values")
    values = ds[dim].values
    if role == "time":
        if not np.issubdtype(values.dtype, np.datetime64):
            calendar = ds[dim].encoding.get("calendar", ds[dim].attrs.get("calendar"))
            if values.dtype == object and calendar is not None:  # decoded to cftime dates: a model calendar
                raise InputError(f"{path}: time coordinate '{dim}' is in the '{calendar}' calendar, whose dates are not real ones; "
                                 "convert it to the standard calendar first (e.g. cdo setcalendar,standard)")
            raise InputError(f"{path}: time coordinate '{dim}' has no CF units ('... since ...')")
    elif not np.all(np.isfinite(values)):
        raise InputError(f"{path}: coordinate '{dim}' has missing values")
    steps = np.diff(values.astype("datetime64[ns]").astype(np.int64) if role == "time" else values)
    if steps.size and not (np.all(steps > 0) or np.all(steps < 0)):
        raise InputError(f"{path}: coordinate '{dim}' is not strictly monotonic")
    if role == "lon":
        values = _longitudes(values, dim, path)
    if role == "depth":
        _refuse_parametric(ds[dim], dim, path)
        if ds[dim].attrs.get("positive") == "up" or np.all(values <= 0) and np.any(values < 0):
            values = -values
    return values


def _refuse_parametric(coord: xr.DataArray, dim: str, path: Path) -> None:
    """A sigma or s-coordinate axis (CF standard name, formula terms, or dimensionless levels in
    −1…0 named sigma) is a fraction of the local water column, not metres: refuse it with advice."""
    attrs = coord.attrs
    named = attrs.get("standard_name") in PARAMETRIC_VERTICAL or "formula_terms" in attrs
    unitless = str(attrs.get("units", "1")).strip().lower() in ("", "1", "none", "level", "layer")
    fractions = coord.size > 0 and np.all(np.abs(coord.values) <= 1.0)
    if named or (dim.lower() == "sigma" and unitless and fractions):
        kind = attrs.get("standard_name", "sigma levels")
        raise InputError(f"{path}: vertical coordinate '{dim}' is {kind}, a terrain-following fraction of the water column, "
                         "not depth in metres; interpolate the file to z levels first (e.g. xroms or xgcm, or the model's own "
                         "z-level output)")


def check_even_spacing(da: xr.DataArray, path: str | Path) -> None:
    """Refuse a ``lon`` or ``lat`` axis whose steps are not all equal (within :data:`EVEN_SPACING`):
    the planning field converts kilometres to cells with one step per axis."""
    for axis in ("lon", "lat"):
        steps = np.diff(da[axis].values)
        if steps.size > 1 and np.max(np.abs(steps - steps.mean())) > EVEN_SPACING * abs(steps.mean()):
            raise InputError(f"{path}: {axis} is not evenly spaced (steps {steps.min():.4g}…{steps.max():.4g}°); "
                             "regrid the file to a regular grid first (e.g. `cdo remapbil` or xESMF)")


def _longitudes(values: np.ndarray, dim: str, path: Path) -> np.ndarray:
    """0–360 longitudes as −180…180, unless wrapping would split the region: a grid crossing 180°
    (e.g. 178…183) keeps its 0–360 values, so that it stays one contiguous ascending axis."""
    if not np.any(values > 180.0):
        return values
    wrapped = np.where(values > 180.0, values - 360.0, values)
    if np.unique(wrapped).size != wrapped.size:
        raise InputError(f"{path}: longitude '{dim}' repeats after wrapping 0..360 to -180..180")
    if values.size > 1 and np.max(np.diff(np.sort(wrapped))) > 1.5 * np.max(np.abs(np.diff(values))):
        return values  # wrapping would open a gap inside the region
    return wrapped


def align_longitudes(da: xr.DataArray, reference) -> xr.DataArray:
    """``da`` (with a ``lon`` axis) in the longitude convention of the ``reference`` grid, ascending
    (a column repeated after wrapping, as 180° and −180° of a global grid, is kept once)."""
    lon = wrap_longitude(da.lon.values, reference)
    if np.allclose(lon, da.lon.values):
        return da
    _, first = np.unique(lon, return_index=True)
    return da.assign_coords(lon=lon).isel(lon=np.sort(first)).sortby("lon")


def decode_temperature(temp: xr.DataArray, land_value: float | None, path: Path, temp_range: tuple[float, float] = TEMP_RANGE,
                       name: str = "temperature") -> xr.DataArray:
    """Land sentinel → NaN and kelvin → °C; check that some water is left and that it is plausible (:func:`check_plausible`).
    The result is labelled with its kind of temperature (:func:`temperature_standard_name` of variable ``name``)."""
    values = temp.data
    if land_value is not None:
        values = np.where(abs(values - land_value) <= 1e-4, np.nan, values)
    units = str(temp.attrs.get("units", "")).lower()
    if units in _KELVIN_UNITS:
        values = values - 273.15
    if not compute(np.isfinite(values).any()):
        raise InputError(f"{path}: temperature is missing everywhere (all NaN, fill or land value)")
    check_plausible(values, path, name, temp_range)
    out = temp.copy(data=values)
    kind = temperature_standard_name(temp.attrs, name)
    out.attrs = {"units": "degC", "standard_name": kind, "long_name": kind.replace("_", " ")}
    return out


def temperature_standard_name(attrs: dict, name: str) -> str:
    """The CF standard name of the temperature a variable holds: its own ``standard_name`` when it is one of
    :data:`STANDARD_NAMES`, else that of its model's name (:data:`COMMON_TEMPERATURE_KINDS`), else
    ``sea_water_temperature``. What decode_temperature labels a temperature with, and every output after it."""
    own = attrs.get("standard_name")
    if own in STANDARD_NAMES["temp"]:
        return str(own)
    return COMMON_TEMPERATURE_KINDS.get(str(name).lower(), "sea_water_temperature")


def check_plausible(values, path: str | Path, name: str, temp_range: tuple[float, float] = TEMP_RANGE) -> None:
    """The one plausibility check of every temperature read (forecast, prior, members, truth; files and API alike):
    numbers, not booleans or text, all within ``temp_range`` °C (NaN ignored; numpy or dask)."""
    kind = (values.dtype if hasattr(values, "dtype") else np.asarray(values).dtype).kind
    if kind not in "iuf":
        raise InputError(f"{path}: '{name}' holds {'booleans' if kind == 'b' else 'values of another type'}, not temperatures in °C")
    check_temperature_range(values, temp_range, f"{path}: '{name}'", "--temp-range")


def load_temperature(ds: xr.Dataset, path: str | Path, land_value: float | None = -10.0,
                     temp_range: tuple[float, float] = TEMP_RANGE) -> xr.DataArray:
    """Temperature of an opened file as canonical ``(time, depth, lat, lon)`` in °C, land NaN, plausible (``temp_range``)."""
    path = Path(path)
    name = find_variable(ds, "temp", path)
    temp = canonical(ds, name, path)
    check_even_spacing(temp, path)
    return decode_temperature(temp, land_value, path, temp_range, name)


def load_currents(ds: xr.Dataset, path: str | Path, required: bool = True) -> tuple[xr.DataArray, xr.DataArray] | None:
    """Eastward and northward velocity (m s-1) of an opened file, canonical; None if absent and optional."""
    path = Path(path)
    names = [find_variable(ds, kind, path, required) for kind in ("u", "v")]
    if None in names:
        return None
    return tuple(canonical(ds, name, path) for name in names)  # type: ignore[return-value]
