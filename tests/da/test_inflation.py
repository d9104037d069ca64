"""Inflation under model error: RTPS and the adaptive prior inflation."""

import numpy as np
import pytest

from auvplan.da.inflation import LIMIT, InnovationStats, inflated, relax_to_prior_spread
from auvplan.da.methods import make_filter


def test_rtps_restores_the_given_share_of_the_lost_spread_and_keeps_the_mean():
    rng = np.random.default_rng(0)
    background = rng.normal(0.0, 2.0, (30, 50))
    analysis = background.mean(axis=0) + 0.25 * (background - background.mean(axis=0)) + 1.0
    relaxed = relax_to_prior_spread(background, analysis, 0.5)
    np.testing.assert_allclose(relaxed.mean(axis=0), analysis.mean(axis=0))
    expected = 0.5 * analysis.std(axis=0) + 0.5 * background.std(axis=0)
    np.testing.assert_allclose(relaxed.std(axis=0), expected)
    assert relax_to_prior_spread(background, analysis, 0.0) is analysis
    np.testing.assert_allclose(relax_to_prior_spread(background, background, 0.9), background)  # no analysis, no change


def test_adaptive_inflation_recovers_an_under_dispersed_priors_factor():
    rng = np.random.default_rng(1)
    stats = InnovationStats()
    for _ in range(20):  # 20 frames of 10 samples; the truth's error is 3 times the members' spread, R = 0.1²
        hx = rng.normal(0.0, 1.0, (40, 10))
        y = hx.mean(axis=0) + rng.normal(0.0, 3.0, 10) + rng.normal(0.0, 0.1, 10)
        stats.add(hx, y, np.full(10, 0.01))
    assert 2.6 < stats.factor() < 3.4
    calibrated = InnovationStats()
    hx = rng.normal(0.0, 1.0, (40, 200))
    calibrated.add(hx, rng.normal(0.0, 0.5, 200), np.full(200, 0.01))  # errors smaller than the spread: never deflated
    assert calibrated.factor() == 1.0
    huge = InnovationStats()
    huge.add(hx, rng.normal(0.0, 100.0, 200), np.full(200, 0.01))
    assert huge.factor() == LIMIT
    members = rng.normal(size=(5, 7))
    np.testing.assert_allclose(inflated(members, 2.0).std(axis=0), 2.0 * members.std(axis=0))
    dry = InnovationStats()
    hx = rng.normal(0.0, 1.0, (40, 10))
    hx[:, 3] = np.nan  # a sample with no water corner: left out, not a NaN factor
    dry.add(hx, hx.mean(axis=0) + rng.normal(0.0, 3.0, 10), np.full(10, 0.01))
    assert 1.5 < dry.factor() < 5.0 and np.isfinite(dry.spread)


def test_the_adaptive_inflation_does_not_compound_over_frames():
    """Each frame's background carries the factor applied before it: the frames apply only its change, so a prior
    under-dispersed by 2 ends inflated by about 2, not 2 to the power of the frames."""
    rng = np.random.default_rng(4)
    stats, carried = InnovationStats(), 1.0
    for _ in range(30):
        hx = carried * rng.normal(0.0, 1.0, (40, 20))  # the background as the window carries it
        y = hx.mean(axis=0) + rng.normal(0.0, 2.0, 20)
        stats.add(hx, y, np.full(20, 1e-4))
        carried *= stats.step()
    assert 1.7 < carried < 2.3 and carried == stats.applied


@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_rtps_out_of_0_to_1_is_refused_for_every_filter(value):
    for name in ("lpf", "pf", "letkf"):
        problems = make_filter(name, rtps=value).problems()
        assert any(p.startswith("rtps: must be between 0 and 1") for p in problems)
