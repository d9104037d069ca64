"""Read an ensemble's members in parallel processes: decompression is the cost, and it is serial.

A compressed netCDF-4 ensemble (zlib, as ``auvplan synth`` and most model archives write it) is
read by one thread at the speed of zlib — ~9 s for the 1.3 GB of a paper-size 64-member
temperature-and-currents ensemble on the 2-core reference CPU, more than the filter takes.
:func:`read_members` splits the members into blocks along the file's own chunk boundaries (so no
stored chunk is decompressed twice) and lets ``workers`` forked processes each decode their
block with xarray — the same decoding (fill values, scale factors) as a serial read — straight
into one memory-mapped buffer that the caller gets as plain numpy arrays. The buffer's file in
``/dev/shm`` (or the temporary folder) is unlinked at once, so nothing is left behind.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import xarray as xr

MIN_BYTES = 64 * 2**20  # below this a serial read is faster than starting processes


def member_blocks(n_members: int, chunk: int, workers: int) -> list[tuple[int, int]]:
    """``[(start, stop), …]``: at most ``workers`` member ranges covering ``0 … n_members``, cut at multiples of ``chunk``."""
    chunks = -(-n_members // chunk)
    per = -(-chunks // max(1, min(workers, chunks)))
    return [(start, min(n_members, start + per * chunk)) for start in range(0, n_members, per * chunk)]


def _scratch_dir(nbytes: int) -> str:
    """``/dev/shm`` (memory) where it is writable and has room for ``nbytes`` twice over, else the temporary folder."""
    shm = Path("/dev/shm")
    if shm.is_dir() and os.access(shm, os.W_OK) and shutil.disk_usage(shm).free > 2 * nbytes:
        return str(shm)
    return tempfile.gettempdir()


def _read_block(path: str, names: list[str], member_dim: str, start: int, stop: int, buffer: str, layout: dict) -> None:
    """Worker: decode members ``start:stop`` of each variable into its slot of the shared buffer."""
    with xr.open_dataset(path, decode_times=False) as ds:
        for name in names:
            offset, shape, dtype = layout[name]
            out = np.memmap(buffer, dtype=dtype, mode="r+", offset=offset, shape=tuple(shape))
            out[start:stop] = ds[name].isel({member_dim: slice(start, stop)}).transpose(member_dim, ...).values
            out.flush()
            del out


def read_members(path: Path, ds: xr.Dataset, names: list[str], member_dim: str, workers: int | None = None,
                 min_bytes: int = MIN_BYTES) -> dict[str, xr.DataArray]:
    """``names`` of ``ds`` (opened lazily from ``path``) decoded into memory as ``{name: DataArray}``, member axis first.

    ``ds`` fixes which members (its ``member_dim`` must be a leading slice ``0 … n`` of the file's)
    and gives the decoded dtypes. ``workers`` (default: the CPUs this process may use, at most 8)
    processes read blocks of members; ensembles under ``min_bytes``, one worker or an uncompressed
    file are read serially here.
    """
    workers = min(8, len(os.sched_getaffinity(0))) if workers is None else workers
    arrays = {name: ds[name].transpose(member_dim, ...) for name in names}
    n_members = ds.sizes[member_dim]
    total = sum(a.size * a.dtype.itemsize for a in arrays.values())
    encoding = ds[names[0]].encoding
    stored = encoding.get("chunksizes")  # None: contiguous
    chunk = stored[ds[names[0]].dims.index(member_dim)] if stored else n_members
    blocks = member_blocks(n_members, chunk, workers)
    if len(blocks) < 2 or total < min_bytes or not encoding.get("zlib", False) and not encoding.get("compression"):
        return {name: a.load() for name, a in arrays.items()}
    layout, offset = {}, 0
    for name, a in arrays.items():
        layout[name] = (offset, a.shape, a.dtype.str)
        offset += -(-(a.size * a.dtype.itemsize) // 64) * 64  # each variable 64-byte aligned
    with tempfile.NamedTemporaryFile(dir=_scratch_dir(offset), prefix="auvplan-members-") as scratch:
        scratch.truncate(offset)
        context = multiprocessing.get_context("fork")  # the children inherit the imports: no start-up cost
        with ProcessPoolExecutor(len(blocks), mp_context=context) as pool:
            jobs = [pool.submit(_read_block, str(path), names, member_dim, start, stop, scratch.name, layout) for start, stop in blocks]
            for job in jobs:
                job.result()
        # the mappings outlive the file's name: the memory is freed with the last array
        return {name: arrays[name].copy(data=np.asarray(np.memmap(scratch.name, dtype=dt, mode="r+", offset=off, shape=tuple(shape))))
                for name, (off, shape, dt) in layout.items()}
