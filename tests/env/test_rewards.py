import numpy as np
import pytest

from auvplan.env import rewards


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


def test_equation_nine():
    assert rewards.total(np.array(6.0), np.array(1.5), np.array(0.5), np.array(-10.0), np.array(0.0)) == pytest.approx(1.5 * 6 + 1.5 - 10)
