import numpy as np
import pytest

from auvplan.env import kinematics
from auvplan.env.kinematics import ANGLES_DEG, STRAIGHT_ON, action_index, decode


def test_action_index_mapping():
    assert STRAIGHT_ON == 40 == action_index(0.0, 0.0)
    assert action_index(-30.0, -30.0) == 0 and action_index(30.0, 30.0) == 80
    assert action_index(7.5, -22.5) == 5 * 9 + 1
    pitch, yaw = decode(np.arange(81))
    np.testing.assert_allclose(np.rad2deg(pitch), np.repeat(ANGLES_DEG, 9))
    np.testing.assert_allclose(np.rad2deg(yaw), np.tile(ANGLES_DEG, 9))
    for bad in (np.array([81]), np.array([-1]), np.array([1.5])):
        with pytest.raises(ValueError):
            decode(bad)


def test_equation_four():
    move = kinematics.displacement_km(7.0, np.deg2rad(30.0), np.deg2rad(90.0), (np.array(1.0), np.array(0.0)), 6.0)
    np.testing.assert_allclose(move, [6.0, 7 * np.cos(np.pi / 6) * 6, 7 * 0.5 * 6], atol=1e-12)


def test_wrap_angle():
    np.testing.assert_allclose(kinematics.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi / 2])), [-np.pi, -np.pi, -np.pi / 2])
