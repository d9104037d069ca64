"""The tracer advection–diffusion core: temperature carried by the currents, layer by layer.

One step of length ``dt`` does, for every layer of every member at once:

1. **advection**, semi-Lagrangian: each water cell looks back along the current,
   ``x_d = x - u·dt``, and takes the field's value there by Catmull-Rom cubic interpolation
   clipped to the four surrounding values (quasi-monotone, after Bermejo & Staniforth 1992).
   The scheme is unconditionally stable, so a 3-hourly step is fine for 1 m s-1 on an 18 km
   grid; bilinear look-back would smear a 100 km eddy by tens of km over 5 days, since its
   numerical diffusion grows with the distance travelled;
2. **diffusion**, explicit 5-point Laplacian with horizontal diffusivity ``kappa_h``
   (m² s-1) and no flux through land;
3. **sources**, ``T += q·dt`` with ``q`` in °C s-1 (e.g. the diurnal surface heating).

Land and seabed cells are NaN; before the look-back they are filled with the nearest water
value of their layer so the coast neither leaks nor cools the water. The synthetic ocean
(:mod:`auvplan.ocean.synth`) makes its nature run, forecast and ensemble with this core, and
the assimilation step advances its members with it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from auvplan.geo import EARTH_RADIUS_M

Velocity = Callable[[float], tuple[np.ndarray, np.ndarray]]
Source = Callable[[float], np.ndarray]


@dataclass(frozen=True)
class OceanGrid:
    """A regular lon/lat/depth grid with its water mask.

    Attributes
    ----------
    lon, lat
        Ascending cell centres, degrees (``nx``, ``ny``).
    depth
        Layer depths, m, positive down (``nz``).
    mask
        ``(nz, ny, nx)`` bool, True for water.
    """

    lon: np.ndarray
    lat: np.ndarray
    depth: np.ndarray
    mask: np.ndarray

    @property
    def dx_m(self) -> np.ndarray:
        """East–west cell size at each latitude, m, ``(ny,)``."""
        return np.deg2rad(np.diff(self.lon).mean()) * EARTH_RADIUS_M * np.cos(np.deg2rad(self.lat))

    @property
    def dy_m(self) -> float:
        """North–south cell size, m."""
        return float(np.deg2rad(np.diff(self.lat).mean()) * EARTH_RADIUS_M)


class TracerModel:
    """Advect and diffuse a tracer ``(..., nz, ny, nx)`` on an :class:`OceanGrid`.

    Parameters
    ----------
    grid
        The grid and water mask.
    kappa_h
        Horizontal diffusivity, m² s-1.
    max_dt
        Longest internal step, s.
    interpolation
        ``cubic`` (quasi-monotone Catmull-Rom, the default) or ``linear`` (bilinear: 4× cheaper
        and more diffusive, for fields that are smooth on the grid scale, such as analysis
        increments).
    """

    def __init__(self, grid: OceanGrid, kappa_h: float = 50.0, max_dt: float = 10800.0, interpolation: str = "cubic"):
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}")
        self.grid, self.kappa_h, self.max_dt = grid, kappa_h, max_dt
        self._interpolate = INTERPOLATIONS[interpolation]
        self._fill = self._nearest_water_index(grid.mask)
        number = np.full(grid.mask.size, -1, np.intp)
        number[grid.mask.ravel()] = np.arange(int(grid.mask.sum()))
        self._source = number[self._fill]  # water number of each cell's filling cell, −1 where its layer is dry
        wet = grid.mask
        self._east = wet & np.roll(wet, -1, axis=2)
        self._east[..., -1] = False
        self._north = wet & np.roll(wet, -1, axis=1)
        self._north[:, -1, :] = False
        _, ny, nx = wet.shape
        self._j, self._i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")

    @staticmethod
    def _nearest_water_index(mask: np.ndarray) -> np.ndarray:
        """Flat index, per cell, of the nearest water cell of the same layer (itself if water)."""
        nz, ny, nx = mask.shape
        index = np.arange(mask.size).reshape(mask.shape)
        for k in range(nz):  # one distance transform per layer
            if mask[k].any() and not mask[k].all():
                _, (jj, ii) = ndimage.distance_transform_edt(~mask[k], return_indices=True)
                index[k] = k * ny * nx + jj * nx + ii
        return index

    def advect(self, temp: np.ndarray, u: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
        """Semi-Lagrangian advection by ``(u, v)`` (m s-1, same shape as ``temp``); float32 stays float32."""
        dtype = np.float32 if temp.dtype == np.float32 else np.float64
        lead = temp.shape[:-3]
        filled = np.nan_to_num(np.take(temp.reshape(lead + (-1,)), self._fill.ravel(), axis=-1).reshape(temp.shape))
        di = np.nan_to_num(u).astype(dtype, copy=False) * (dt / self.grid.dx_m[:, None]).astype(dtype)
        dj = np.nan_to_num(v).astype(dtype, copy=False) * dtype(dt / self.grid.dy_m)
        j, i = self._j.astype(dtype, copy=False), self._i.astype(dtype, copy=False)
        return self._interpolate(filled, j - dj, i - di)

    def advect_water(self, values: np.ndarray, u: tuple[np.ndarray, np.ndarray], v: tuple[np.ndarray, np.ndarray], dt: float) -> np.ndarray:
        """Bilinear look-back of fields given at the water cells only, along the mean of two frames' currents.

        ``values`` ``(N, n)``: the ``n`` water cells in C order (land filled from the nearest water of its layer, as
        :meth:`advect` fills it); ``u``, ``v``: the currents ``(N, L, H, W)`` (m s-1) of the two frames, their mean
        taken in float32 with non-finite values as 0. Returns float32 ``(N, n)``, equal to :meth:`advect` with
        ``interpolation="linear"`` by that mean at the water cells. Runs a compiled kernel (:mod:`auvplan.ocean.lookback`).
        """
        from auvplan.ocean.lookback import bilinear_water

        layer, row, col = (index.astype(np.intp) for index in np.nonzero(self.grid.mask))
        scale_x = (dt / self.grid.dx_m).astype(np.float32)
        values = np.ascontiguousarray(values, dtype=np.float32)  # (no copy when given float32)
        return bilinear_water(values, *u, *v, self._source, layer, row, col, scale_x, np.float32(dt / self.grid.dy_m))

    def diffuse(self, temp: np.ndarray, dt: float) -> np.ndarray:
        """Explicit diffusion over ``dt`` with no flux through land, sub-stepped to stay stable."""
        if self.kappa_h == 0:
            return temp
        courant = self.kappa_h * dt * (1 / self.grid.dx_m.min() ** 2 + 1 / self.grid.dy_m**2)
        n_sub = max(1, int(np.ceil(courant / 0.4)))
        out = temp
        for _ in range(n_sub):
            filled = np.nan_to_num(out)
            flux_e = np.where(self._east, np.diff(filled, axis=-1, append=filled[..., -1:]), 0.0) / self.grid.dx_m[:, None] ** 2
            flux_n = np.where(self._north, np.diff(filled, axis=-2, append=filled[..., -1:, :]), 0.0) / self.grid.dy_m**2
            divergence = flux_e - np.roll(flux_e, 1, axis=-1) + flux_n - np.roll(flux_n, 1, axis=-2)
            out = out + self.kappa_h * dt / n_sub * divergence
        return out

    def step(self, temp: np.ndarray, u: np.ndarray, v: np.ndarray, dt: float, source: np.ndarray | None = None) -> np.ndarray:
        """Advance ``temp`` by ``dt`` seconds; land stays NaN."""
        out = self.diffuse(self.advect(temp, u, v, dt), dt)
        if source is not None:
            out = out + source * dt
        return np.where(self.grid.mask, out, np.nan)

    def run(self, temp0: np.ndarray, times: np.ndarray, velocity: Velocity, source: Source | None = None) -> np.ndarray:
        """Integrate from ``times[0]`` and return the state at every time.

        Parameters
        ----------
        temp0
            Initial state ``(..., nz, ny, nx)``, °C.
        times
            Output times, s, ascending; ``times[0]`` is the time of ``temp0``.
        velocity
            ``velocity(t) -> (u, v)``, m s-1, broadcastable to ``temp0``; evaluated at mid-step.
        source
            ``source(t) -> q``, °C s-1, broadcastable to ``temp0``; or None.

        Returns
        -------
        numpy.ndarray
            ``(len(times), ..., nz, ny, nx)``.
        """
        state = np.where(self.grid.mask, temp0, np.nan)
        frames = [state]
        for start, end in zip(times[:-1], times[1:]):
            n_sub = max(1, int(np.ceil((end - start) / self.max_dt - 1e-9)))
            dt = (end - start) / n_sub
            for sub in range(n_sub):
                mid = start + (sub + 0.5) * dt
                u, v = velocity(mid)
                q = source(mid) if source is not None else None
                state = self.step(state, np.broadcast_to(u, state.shape), np.broadcast_to(v, state.shape), dt, q)
            frames.append(state)
        return np.stack(frames)


def _catmull_rom(t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Weights of the nodes at offsets −1, 0, 1, 2 for a fraction ``t`` in [0, 1]."""
    t2, t3 = t * t, t * t * t
    return (0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t), 0.5 * (t3 - t2))


def monotone_cubic(field: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Interpolate each 2-D slice of ``field`` at fractional indices, without new extrema.

    Parameters
    ----------
    field
        ``(..., ny, nx)`` finite values (float32 or float64; the result has the same type).
    y, x
        Row and column positions (index units), broadcastable to ``field``; clamped to the grid.

    Returns
    -------
    numpy.ndarray
        Catmull-Rom cubic values clipped to the range of the four nearest nodes.
    """
    ny, nx = field.shape[-2:]
    dtype = field.dtype
    y = np.clip(np.broadcast_to(y, field.shape), 0, ny - 1)
    x = np.clip(np.broadcast_to(x, field.shape), 0, nx - 1)
    j0 = np.minimum(y.astype(np.intp), ny - 2)  # floor: positions are non-negative
    i0 = np.minimum(x.astype(np.intp), nx - 2)
    wy, wx = _catmull_rom((y - j0).astype(dtype)), _catmull_rom((x - i0).astype(dtype))
    n_slices = int(np.prod(field.shape[:-2], dtype=int))
    base = (np.arange(n_slices) * (ny * nx)).reshape(field.shape[:-2] + (1, 1))
    flat = np.ascontiguousarray(field).reshape(-1)
    columns = [base + np.clip(i0 + b - 1, 0, nx - 1) for b in range(4)]
    out = np.zeros(field.shape, dtype)
    low, high = np.full(field.shape, np.inf, dtype), np.full(field.shape, -np.inf, dtype)
    for a in range(4):  # separable: along x within each of the 4 rows, then along y
        row_offset = np.clip(j0 + a - 1, 0, ny - 1) * nx
        row = np.zeros(field.shape, dtype)
        for b in range(4):
            node = flat[row_offset + columns[b]]
            row += wx[b] * node
            if a in (1, 2) and b in (1, 2):
                np.minimum(low, node, out=low)
                np.maximum(high, node, out=high)
        out += wy[a] * row
    return np.clip(out, low, high, out=out)


def bilinear(field: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Bilinear values of each 2-D slice of ``field`` ``(..., ny, nx)`` at fractional (clamped) indices."""
    ny, nx = field.shape[-2:]
    dtype = field.dtype
    y = np.clip(np.broadcast_to(y, field.shape), 0, ny - 1)
    x = np.clip(np.broadcast_to(x, field.shape), 0, nx - 1)
    j0 = np.minimum(y.astype(np.intp), ny - 2)
    i0 = np.minimum(x.astype(np.intp), nx - 2)
    fy, fx = (y - j0).astype(dtype), (x - i0).astype(dtype)
    n_slices = int(np.prod(field.shape[:-2], dtype=int))
    corner = (np.arange(n_slices) * (ny * nx)).reshape(field.shape[:-2] + (1, 1)) + j0 * nx + i0
    flat = np.ascontiguousarray(field).reshape(-1)
    top = flat[corner] * (1 - fx) + flat[corner + 1] * fx
    bottom = flat[corner + nx] * (1 - fx) + flat[corner + nx + 1] * fx
    return top * (1 - fy) + bottom * fy


INTERPOLATIONS = {"cubic": monotone_cubic, "linear": bilinear}
