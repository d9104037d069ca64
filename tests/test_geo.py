"""auvplan.geo: longitudes in the convention of a grid."""

import numpy as np

from auvplan.geo import wrap_longitude


def test_longitudes_move_by_whole_turns_into_the_grids_convention_and_nan_stays():
    np.testing.assert_array_equal(wrap_longitude([-170.0, 190.0, 0.0, np.nan], [170.0, 200.0]), [190.0, 190.0, 360.0, np.nan])
    np.testing.assert_array_equal(wrap_longitude([350.0, 112.5], [-20.0, 20.0]), [-10.0, 112.5])
    inside = np.array([112.1234567, 117.0])
    assert (wrap_longitude(inside, [112.0, 117.0]) == inside).all()  # left as they are, not shifted and back (no rounding)
