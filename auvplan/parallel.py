"""Where the heavy array work runs: in this process, or on a ``dask.distributed`` cluster.

The core install has no dask. With ``--chunks`` (``prep``, ``assimilate``) arrays become
dask-backed and are computed block by block; with ``--workers N`` a ``LocalCluster`` of N
single-threaded worker processes runs the blocks, with ``--scheduler ADDRESS`` an existing
cluster does. Every function here takes plain numpy too, and then runs the same arithmetic
in one piece, so the in-memory and the dask runs give the same numbers.
"""

from __future__ import annotations

import contextlib
import copy
import logging
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from auvplan.errors import ConfigError, ResourceError, first_line

INSTALL_HINT = "pip install 'auvplan[dask]'"


def require_dask(option: str):
    """Import ``dask.array`` or fail with a one-line hint naming the option that needs it."""
    try:
        import dask.array as dask_array
    except ImportError:
        raise ConfigError(f"{option} needs dask: {INSTALL_HINT}") from None
    return dask_array


def parse_chunks(text: str | None, dims: Sequence[str]) -> dict[str, int | str] | None:
    """``"lat=64,lon=64"`` → ``{"lat": 64, "lon": 64}``; ``"auto"`` → every dim ``"auto"``; None → None.

    Only ``dims`` may be chunked (the others stay whole because a step needs them whole).
    """
    if text is None:
        return None
    require_dask("--chunks")
    if text.strip() == "auto":
        return {dim: "auto" for dim in dims}
    chunks: dict[str, int | str] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, _, size = item.partition("=")
        if name not in dims:
            raise ConfigError(f"--chunks: '{name}' cannot be chunked here; use {', '.join(dims)} (or 'auto')")
        try:
            chunks[name] = int(size)
        except ValueError:
            raise ConfigError(f"--chunks: '{item}' needs a whole number of cells, e.g. {name}=64") from None
        if chunks[name] < 1:
            raise ConfigError(f"--chunks: '{item}' must be at least 1")
    if not chunks:
        raise ConfigError(f"--chunks: give e.g. '{dims[-1]}=64' or 'auto', got '{text}'")
    return chunks


@contextlib.contextmanager
def cluster(scheduler: str | None = None, workers: int | None = None, memory_limit: str | None = None,
            processes: bool = True) -> Iterator[object | None]:
    """A ``distributed.Client`` for the duration of a step, or None when neither option is given.

    ``workers`` starts a ``LocalCluster`` of that many single-threaded workers — processes, each
    capped at ``memory_limit`` (e.g. ``"2GB"``), or with ``processes=False`` threads of this
    process, which share its arrays without copying them; ``scheduler`` connects to a running
    cluster instead.
    """
    if memory_limit is not None and workers is None:
        raise ConfigError("--worker-memory caps the workers of --workers (a --scheduler's workers have their own)")
    if scheduler is None and workers is None:
        yield None
        return
    if scheduler is not None and workers is not None:
        raise ConfigError("give either --scheduler or --workers, not both")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    try:
        from distributed import Client, LocalCluster
        from distributed.scheduler import KilledWorker
    except ImportError:
        raise ConfigError(f"--{'scheduler' if scheduler else 'workers'} needs dask.distributed: {INSTALL_HINT}") from None
    import dask

    _check_memory_limit(memory_limit)
    with contextlib.ExitStack() as stack:
        stack.enter_context(_quiet("distributed"))
        # task-based rechunking: the field's rechunks are small and many, and the peer-to-peer
        # method's buffers overran workers capped at a few hundred MB
        stack.enter_context(dask.config.set({"array.rechunk.method": "tasks"}))
        if scheduler is None:
            local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes, dashboard_address=":0",
                                 memory_limit=memory_limit or "auto")
            client = stack.enter_context(Client(stack.enter_context(local)))
        else:
            from distributed import client as clients

            saved, registered = copy.deepcopy(dask.config.config), set(clients._global_clients)
            try:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            except (OSError, ValueError, TypeError) as err:  # (ValueError, TypeError: an address dask cannot parse)
                # a Client that failed to start leaves itself as dask's default scheduler, in dask's config and as
                # distributed's default client (which dask.base.get_scheduler, and xarray's file locks, would use next):
                # both as they were (distributed has no public way to drop a client that never started)
                dask.config.config.clear()
                dask.config.config.update(saved)
                for key in set(clients._global_clients) - registered:
                    del clients._global_clients[key]
                raise ConfigError(f"--scheduler {scheduler}: cannot connect ({first_line(err)}); give an address such as "
                                  "tcp://host:8786") from None
        try:
            yield client
        except KilledWorker as err:
            raise ResourceError(
                f"dask workers died {err.allowed_failures + 1} times running one task (out of memory?); give them more "
                "memory (--worker-memory) or use smaller --chunks"
            ) from None


def _check_memory_limit(text: str | None) -> None:
    """Refuse a ``--worker-memory`` that is not a positive size (``2GB``, ``512MiB``) before any worker starts."""
    if text is None or text == "auto":
        return
    from dask.utils import parse_bytes

    try:
        size = parse_bytes(text)
    except (ValueError, TypeError, OverflowError):
        size = None
    if size is None or size <= 0:
        raise ConfigError(f"--worker-memory must be a positive size such as 2GB or 512MiB (or auto), got '{text}'")


@contextlib.contextmanager
def _quiet(name: str) -> Iterator[None]:
    """Only warnings and errors of logger ``name`` while the block runs (dask's start-up chatter is INFO)."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


def is_lazy(values) -> bool:
    """True for a dask array (anything with ``map_blocks``), False for numpy."""
    return hasattr(values, "map_blocks")


def map_whole(func: Callable[[np.ndarray], np.ndarray], values, whole: dict[int, int]):
    """Apply ``func`` to numpy ``values``, or to each block of dask ``values`` with the axes of
    ``whole`` unchunked; ``whole`` maps each such axis to its length in ``func``'s output."""
    if not is_lazy(values):
        return func(values)
    values = values.rechunk({axis: -1 for axis in whole})
    chunks = tuple((whole[axis],) if axis in whole else c for axis, c in enumerate(values.chunks))
    return values.map_blocks(func, chunks=chunks, dtype=np.float64)


def elementwise(func: Callable[[np.ndarray], np.ndarray], values):
    """``func`` applied to numpy ``values``, or block by block to dask ``values`` (same shape out)."""
    return values.map_blocks(func, dtype=np.float64) if is_lazy(values) else func(values)


class Frames:
    """Frames ``values[:, k]`` of a numpy or dask ``(member, time, ...)`` array, for a filter that walks
    the frames in order: a dask array is read one time-chunk at a time (each stored block once)."""

    def __init__(self, values):
        self.values = values
        self._start, self._block = 0, values if not is_lazy(values) else None
        self._bounds = np.cumsum((0,) + values.chunks[1]) if is_lazy(values) else np.array([0, values.shape[1]])

    def __getitem__(self, k: int) -> np.ndarray:
        stop = self._start + (0 if self._block is None else self._block.shape[1])
        if not self._start <= k < stop:
            chunk = int(np.searchsorted(self._bounds, k, side="right")) - 1
            self._start = int(self._bounds[chunk])
            self._block = compute(self.values[:, self._start : self._bounds[chunk + 1]])
        return self._block[:, k - self._start]


def compute(values) -> np.ndarray:
    """A numpy array of numpy or dask ``values`` (computed on the active scheduler)."""
    return np.asarray(values.compute() if is_lazy(values) else values)


def n_workers(client) -> int:
    """Number of workers of a ``distributed`` client (1 without one)."""
    return 1 if client is None else max(1, len(client.scheduler_info(n_workers=-1)["workers"]))


def map_items(client, func: Callable, items: Sequence, *shared) -> list:
    """``[func(item, *shared) for item in items]``, on the cluster's workers when ``client`` is given.

    ``shared`` arguments are sent to the workers once (scattered), not once per item.
    """
    if client is None:
        return [func(item, *shared) for item in items]
    remote = [client.scatter(value, broadcast=True, hash=False) for value in shared]
    sent = client.scatter(list(items), hash=False)  # hash=False: no tokenising of tens of MB per call
    return client.gather(client.map(func, sent, *[[r] * len(items) for r in remote], pure=False))
