import numpy as np
import pytest

from auvplan.env import rewards
from auvplan.env.scenario import Rewards
from auvplan.planners.base import TRACKED


@pytest.mark.parametrize(
    "score, expected",
    [(-3.5, -2), (-3.0, -1), (-2.5, -1), (-2.0, 0), (-1.5, 0), (-1.0, 2), (-0.5, 2), (0.0, 4), (0.5, 4),
     (1.0, 6), (1.5, 6), (2.0, 8), (2.5, 8), (3.0, 10), (4.0, 10)],
)
def test_every_threshold_of_equation_ten(score, expected):
    assert rewards.r_grad(np.array([score]))[0] == expected


def test_collaboration_below_and_above_d_min():
    far = np.array([[0.0, 30.0, 40.0], [30.0, 0.0, 50.0], [40.0, 50.0, 0.0]])
    np.testing.assert_allclose(rewards.r_collab(far, 10.0, 0.3, -10.0), [0.1 * 70, 0.1 * 80, 0.1 * 90])
    near = far.copy()
    near[0, 1] = near[1, 0] = 5.0
    np.testing.assert_allclose(rewards.r_collab(near, 10.0, 0.3, -10.0), [-10.0, -10.0, 0.1 * 90])
    assert rewards.r_collab(np.zeros((1, 1)), 10.0, 0.3, -10.0)[0] == 0.0


def test_current_reward_is_the_cosine():
    heading = np.array([0.0, 0.0, 0.0, np.pi / 2])
    u, v = np.array([0.5, -0.5, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.2])
    np.testing.assert_allclose(rewards.r_cur(heading, u, v), [1.0, -1.0, 0.0, 1.0])
    np.testing.assert_allclose(rewards.r_cur(np.array([0.0]), np.array([0.0]), np.array([0.3])), [0.0], atol=1e-12)


def test_equation_nine_sums_the_table_once():
    parts = {"r_grad": np.array(6.0), "r_info": np.array(2.0), "r_collab": np.array(1.5), "r_cur": np.array(0.5),
             "r_obst": np.array(-10.0), "r_range": np.array(0.0)}
    weights = {"r_grad": 1.0, "r_info": 0.25, "r_collab": 1.0, "r_obst": 1.0, "r_range": 1.0}
    assert rewards.combine(parts, weights) == pytest.approx(1.5 * (6 + 0.5) + 1.5 - 10)
    assert rewards.combine(parts, weights, current_factor=False) == pytest.approx(6 + 0.5 + 1.5 - 10)


def test_weights_follow_the_sampling_mix():
    cfg = Rewards(sampling="0.3 gradient + 2 info")
    assert rewards.weights(cfg) == {"r_grad": 0.3, "r_info": 2.0, "r_collab": 1.0, "r_obst": 1.0, "r_range": 1.0}
    assert rewards.weights(cfg, {"gradient": 0.0, "info": 1.0})["r_grad"] == 0.0


def test_every_term_is_a_column_of_the_paths():
    assert set(rewards.TERMS) <= set(TRACKED)
    assert rewards.sampling_names() == {"gradient": "r_grad", "info": "r_info"} and rewards.TERMS[rewards.FACTOR].factor
