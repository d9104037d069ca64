"""The compiled per-frame passes equal their numpy definitions to the bit."""

import numpy as np
import pytest

from auvplan.da.kernels import background_at, frame_moments, shared_draw


@pytest.mark.parametrize("members", [1, 2, 33])
def test_moments_and_increment_equal_numpy(members):
    rng = np.random.default_rng(members)
    frame = (20 + rng.normal(size=(members, 5000))).astype(np.float32)  # a frame of the grid, float32 as files store it
    cells = np.sort(rng.choice(5000, 4500, replace=False))
    increment = rng.normal(0, 0.1, (members, cells.size)).astype(np.float32)
    background = background_at(frame, cells, increment)
    np.testing.assert_array_equal(background, frame[:, cells].astype(np.float64) + increment)
    analysis = background + rng.normal(0, 0.01, background.shape)
    mean, spread, prior_mean, carried = frame_moments(analysis, frame, cells)
    np.testing.assert_array_equal(mean, analysis.mean(axis=0))
    np.testing.assert_array_equal(spread, analysis.std(axis=0, ddof=1) if members > 1 else 0.0)
    np.testing.assert_array_equal(prior_mean, frame[:, cells].astype(np.float64).mean(axis=0))
    np.testing.assert_array_equal(carried, (analysis - frame[:, cells]).astype(np.float32))


def test_shared_draw_is_searchsorted_per_point():
    rng = np.random.default_rng(0)
    weights = rng.random((300, 16)) ** 8
    weights[:5] = np.eye(16)[0]  # all weight on one particle
    weights /= weights.sum(axis=1, keepdims=True)
    cumulative = np.cumsum(weights, axis=1)
    cumulative[:, -1] = 1.0
    positions = (rng.random() + np.arange(16)) / 16
    expected = np.stack([np.searchsorted(row, positions, side="right") for row in cumulative])
    np.testing.assert_array_equal(shared_draw(cumulative, positions), expected)
