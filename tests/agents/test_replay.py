import numpy as np
import pytest

from auvplan.agents.replay import SequenceReplay


def episodes(n, steps, start):
    """Sequences whose every entry encodes (episode id, step) so that mixing would show."""
    ids = start + np.arange(n)
    return {
        "frames": np.broadcast_to(np.arange(steps + 1), (n, steps + 1)),
        "pos": np.repeat(ids[:, None, None], steps + 1, axis=1) * np.ones(3),
        "heading": np.repeat(ids[:, None], steps + 1, axis=1).astype(float),
        "pitch": np.zeros((n, steps + 1)),
        "actions": np.full((n, steps), 40),
        "rewards": ids[:, None] + np.arange(steps) / 100.0,
        "dones": np.broadcast_to(np.arange(steps) == steps - 1, (n, steps)),
    }


def test_sampling_never_crosses_episode_boundaries():
    replay = SequenceReplay(capacity=20 * 50, steps=20, seed=0)
    for round_ in range(8):  # wraps around the 50-sequence ring
        replay.add(**episodes(10, 20, start=10 * round_))
    assert len(replay) == 50
    batch = replay.sample(200)
    ids = batch.heading[:, 0]
    assert np.all(batch.heading == ids[:, None]) and np.all(batch.pos[..., 0] == ids[:, None])
    assert np.all(np.floor(batch.rewards) == ids[:, None])
    assert np.all(batch.dones[:, -1]) and not batch.dones[:, :-1].any()
    assert ids.min() >= 30  # the oldest were overwritten


def test_replay_owns_its_generator_and_restores_it():
    a, b = SequenceReplay(2000, 20, seed=3), SequenceReplay(2000, 20, seed=3)
    for replay in (a, b):
        replay.add(**episodes(30, 20, start=0))
    np.testing.assert_array_equal(a.sample(8).heading, b.sample(8).heading)
    state = a.state_dict()
    expected = a.sample(8).heading
    c = SequenceReplay(2000, 20, seed=99)
    c.load_state_dict(state)
    np.testing.assert_array_equal(c.sample(8).heading, expected)


def test_paper_capacity_is_compact():
    replay = SequenceReplay(1_000_000, 20)
    assert replay.bytes_per_transition < 64
    assert replay.nbytes < 256 * 2**20
    with pytest.raises(ValueError):
        SequenceReplay(100, 20).sample(1)
