"""What the AUVs observe (docs/environment.md, "Observations"), vectorised over any leading dims.

The global field is held once, in ``global_frames`` ``(T, C_g, L, H, W)`` with channels
:data:`GLOBAL_CHANNELS` (RankGauss temperature, RankGauss gradient of the coming step — zero at
the last frame — and the water mask); an observation only carries the frame index into it.
Each AUV also sees the 5 × 5 × 5 cells around it (:meth:`Observer.local_patches`) and its own
state (:meth:`Observer.self_state`, :data:`SELF_FEATURES`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from auvplan.env.grid import FieldGrid
from auvplan.env.obstacles import ObstacleField

PATCH = 5
PAD = PATCH // 2
GLOBAL_CHANNELS = ("temp_rg", "dtemp_rg_next", "mask")
SELF_FEATURES = ("x", "y", "z", "cos_heading", "sin_heading", "pitch", "time")
SUMMARY_CELLS = (4, 4, 4)  # (layers, lat, lon) blocks of the coarse global summary: 3 · 64 = 192 values a frame


class Observer:
    """The observations of AUVs on one field among one mission's obstacles (static data only: shared by copies of an env).

    Parameters
    ----------
    field
        A field.nc dataset.
    grid, obstacles
        The environment's grid geometry and obstacles.
    steps
        Moves per episode (the self state's progress is ``frame / steps``).
    step_hours
        Hours per move (dynamic obstacles move with time).

    Attributes
    ----------
    padded
        ``(T, 3, L+4, H+4, W+4)`` float32: the global channels with a border of 2 zero cells (what a patch can reach).
    global_frames
        ``(T, 3, L, H, W)``: a view of ``padded`` without the border.
    patch_shape
        ``(3, 5, 5, 5)``.
    extent
        ``(3,)`` the x, y, z index extent that the self state's position divides by (its [0, 1]).
    """

    def __init__(self, field: xr.Dataset, grid: FieldGrid, obstacles: ObstacleField, steps: int, step_hours: float):
        self.grid, self.obstacles, self.steps, self.step_hours = grid, obstacles, steps, step_hours
        self.padded = _padded_frames(field, PAD)
        self.global_frames = self.padded[:, :, PAD:-PAD, PAD:-PAD, PAD:-PAD]  # a view: the field is held once
        self.patch_shape = (len(GLOBAL_CHANNELS), PATCH, PATCH, PATCH)
        L, H, W = grid.shape
        self.extent = np.array([max(W - 1, 1), max(H - 1, 1), max(L - 1, 1)], float)
        self._occupancy = np.pad(obstacles.static_occupancy, PAD, constant_values=True).ravel()
        self._patch_offsets = _patch_offsets(self.padded.shape[2:])

    def local_patches(self, pos: np.ndarray, frame: int) -> np.ndarray:
        """Field, gradient and obstacle occupancy in the 5 × 5 × 5 cells (layer, lat, lon) around
        each position ``(..., 3)`` at ``frame``: ``(..., 3, 5, 5, 5)`` float32."""
        _, _, Hp, Wp = self.padded.shape[1:]
        iz, iy, ix = self.grid.nearest_cell(pos)
        index = (((iz + PAD) * Hp + iy + PAD) * Wp + ix + PAD)[..., None] + self._patch_offsets  # (..., 125)
        planes = self.padded[frame].reshape(self.padded.shape[1], -1)
        patches = np.empty(pos.shape[:-1] + (3, PATCH**3), np.float32)
        patches[..., 0, :] = planes[0].take(index)
        patches[..., 1, :] = planes[1].take(index)
        occupied = self._occupancy.take(index)
        if len(self.obstacles.dynamic_lo):
            offsets = np.arange(PATCH) - PAD
            occupied |= self.obstacles.in_dynamic_cells(
                (iz[..., None] + offsets)[..., :, None, None],
                (iy[..., None] + offsets)[..., None, :, None],
                (ix[..., None] + offsets)[..., None, None, :],
                frame * self.step_hours,
            ).reshape(index.shape)
        patches[..., 2, :] = occupied
        return patches.reshape(pos.shape[:-1] + self.patch_shape)

    def self_state(self, pos: np.ndarray, heading: np.ndarray, pitch: np.ndarray, frame) -> np.ndarray:
        """``(..., 7)`` float32: position normalised over the grid, cos/sin heading, pitch / 30°, progress."""
        progress = np.broadcast_to(np.asarray(frame, float) / self.steps, heading.shape)
        features = (np.cos(heading), np.sin(heading), pitch / np.deg2rad(30.0), progress)
        return np.concatenate([pos / self.extent] + [f[..., None] for f in features], axis=-1).astype(np.float32)


def summary_frames(global_frames: np.ndarray, cells: tuple[int, int, int] = SUMMARY_CELLS) -> np.ndarray:
    """A coarse summary of every global frame: the block means of ``global_frames`` ``(T, C, L, H, W)`` over
    ``cells`` ``(l, h, w)`` near-equal blocks of layers, latitudes and longitudes (the edges of
    ``numpy.array_split``), ``(T, C, l, h, w)`` float32.

    Land counts as 0 (as in the frames), so the mask channel's block mean is the block's water fraction.
    Each block dimension is at most the grid's (a 10-layer field summarised in 4 layers: blocks of 3, 3, 2, 2).
    """
    out = global_frames.astype(np.float64)
    for axis, n in zip((2, 3, 4), cells):
        size = global_frames.shape[axis]
        if not 1 <= n <= size:
            raise ValueError(f"summary cells: {n} blocks along an axis of {size} cells (1 to {size})")
        starts = np.array([block[0] for block in np.array_split(np.arange(size), n)])
        counts = np.diff(np.append(starts, size))
        shape = [1] * out.ndim
        shape[axis] = n
        out = np.add.reduceat(out, starts, axis=axis) / counts.reshape(shape)
    return out.astype(np.float32)


def _padded_frames(field: xr.Dataset, pad: int) -> np.ndarray:
    """``(T, 3, L+2p, H+2p, W+2p)`` float32: RankGauss temperature, the coming step's RankGauss
    gradient (zero at the last frame) and the water mask, with a border of ``pad`` zero cells."""
    temp = np.nan_to_num(field["temp_rg"].values, nan=0.0)
    grad = np.nan_to_num(field["dtemp_rg"].values, nan=0.0)
    T, L, H, W = temp.shape
    frames = np.zeros((T, len(GLOBAL_CHANNELS), L + 2 * pad, H + 2 * pad, W + 2 * pad), np.float32)
    inner = (slice(pad, pad + L), slice(pad, pad + H), slice(pad, pad + W))
    frames[(slice(None), 0) + inner] = temp
    frames[(slice(0, T - 1), 1) + inner] = grad
    frames[(slice(None), 2) + inner] = field["mask"].values
    return frames


def _patch_offsets(padded_shape: tuple[int, int, int]) -> np.ndarray:
    """Flat-index offsets of the 5 × 5 × 5 cells around a cell of a padded ``(L, H, W)`` volume, (z, y, x) order."""
    _, Hp, Wp = padded_shape
    d = np.arange(PATCH) - PAD
    return ((d[:, None, None] * Hp + d[None, :, None]) * Wp + d[None, None, :]).ravel()
