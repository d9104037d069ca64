"""auvplan.parallel: chunk options, the cluster context, blocks on numpy and dask, frames in order."""

import dask.array as dask_array
import numpy as np
import pytest

from auvplan.errors import ConfigError
from auvplan.parallel import Frames, cluster, elementwise, map_items, map_whole, n_workers, parse_chunks


def test_chunk_options():
    assert parse_chunks(None, ("lat", "lon")) is None
    assert parse_chunks("lat=64, lon=32", ("depth", "lat", "lon")) == {"lat": 64, "lon": 32}
    assert parse_chunks("auto", ("member", "lat")) == {"member": "auto", "lat": "auto"}
    for text, message in (("time=3", "'time' cannot be chunked"), ("lat=x", "whole number"), ("lat=0", "at least 1"), (",", "give e.g.")):
        with pytest.raises(ConfigError, match=message):
            parse_chunks(text, ("depth", "lat", "lon"))


@pytest.mark.parametrize("kwargs, message", [({"scheduler": "tcp://x:1", "workers": 2}, "not both"), ({"workers": 0}, "at least 1"),
                                             ({"memory_limit": "1GB"}, "--worker-memory")])
def test_cluster_options_are_checked(kwargs, message):
    with pytest.raises(ConfigError, match=message), cluster(**kwargs):
        pass


def test_no_cluster_without_options():
    with cluster() as client:
        assert client is None and n_workers(client) == 1


def test_blocks_give_the_numbers_of_the_whole_array():
    values = np.random.default_rng(0).normal(size=(5, 4, 6, 7))
    lazy = dask_array.from_array(values, chunks=(2, 2, 3, 3))
    weights = np.random.default_rng(1).normal(size=(9, 5))
    along_time = lambda block: np.tensordot(weights, block, axes=(1, 0))  # noqa: E731
    np.testing.assert_array_equal(map_whole(along_time, lazy, {0: 9}).compute(), along_time(values))
    column_sums = lambda block: np.cumsum(block, axis=1)  # noqa: E731  (needs axis 1 whole)
    np.testing.assert_array_equal(map_whole(column_sums, lazy, {1: 4}).compute(), column_sums(values))
    np.testing.assert_array_equal(elementwise(np.exp, lazy).compute(), np.exp(values))


def test_frames_are_read_one_time_chunk_at_a_time():
    values = np.arange(3 * 7 * 2, dtype=float).reshape(3, 7, 2)
    lazy = dask_array.from_array(values, chunks=(3, 3, 2))
    frames = Frames(lazy)
    for k in (0, 1, 2, 3, 6, 5):  # forwards, then back into an earlier chunk
        np.testing.assert_array_equal(frames[k], values[:, k])
    assert frames._start == 3  # noqa: SLF001 - the chunk of frames 3..5 is the one held
    np.testing.assert_array_equal(Frames(values)[4], values[:, 4])


def square_plus(item, offset):
    return item**2 + offset


def test_items_on_the_workers_equal_items_here(dask_client):
    items = [np.arange(4.0) * k for k in range(5)]
    here = map_items(None, square_plus, items, np.ones(4))
    there = map_items(dask_client, square_plus, items, np.ones(4))
    assert n_workers(dask_client) == 2
    for a, b in zip(here, there):
        np.testing.assert_array_equal(a, b)


def test_workers_that_die_become_a_one_line_error():
    from distributed.scheduler import KilledWorker

    from auvplan.errors import ResourceError

    with pytest.raises(ResourceError, match="out of memory.*--worker-memory"), cluster(workers=1):
        raise KilledWorker("task", None, 3)
