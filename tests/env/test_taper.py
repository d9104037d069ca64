"""auvplan.env.taper: the compiled Gaspari–Cohn of one distance is the filters' localisation taper."""

import numpy as np

from auvplan.da.localize import gaspari_cohn
from auvplan.env.taper import taper


def test_the_compiled_taper_is_the_filters_gaspari_cohn_at_every_distance():
    distance = np.linspace(-60.0, 60.0, 481)
    np.testing.assert_allclose([taper(d, 50.0) for d in distance], gaspari_cohn(distance, 50.0), rtol=0, atol=1e-14)
    assert taper(0.0, 50.0) == 1.0 and taper(50.0, 50.0) == 0.0
