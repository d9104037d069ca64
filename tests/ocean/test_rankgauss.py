import numpy as np
import pytest
from scipy.special import ndtri

from auvplan.ocean.rankgauss import CLIP, RankGauss


@pytest.fixture
def skewed():
    return np.random.default_rng(1).gamma(shape=1.5, scale=2.0, size=50_000)


def test_output_is_standard_normal(skewed):
    scores = RankGauss().fit_transform(skewed)
    assert abs(scores.mean()) < 0.02
    assert abs(scores.std() - 1.0) < 0.03
    assert abs(np.median(scores)) < 0.02


def test_transform_is_monotone(skewed):
    ordered = np.sort(skewed)
    scores = RankGauss().fit(skewed).transform(ordered)
    assert np.all(np.diff(scores) >= 0)
    assert scores[0] < -3 and scores[-1] > 3


def test_inverse_round_trip(skewed):
    transform = RankGauss().fit(skewed)
    probe = np.quantile(skewed, [0.01, 0.2, 0.5, 0.8, 0.99])
    back = transform.inverse_transform(transform.transform(probe))
    np.testing.assert_allclose(back, probe, rtol=1e-6)


def test_nan_passes_through(skewed):
    values = skewed[:10].copy()
    values[[2, 7]] = np.nan
    transform = RankGauss().fit(values)
    scores = transform.transform(values)
    assert np.isnan(scores[[2, 7]]).all() and np.isfinite(np.delete(scores, [2, 7])).all()
    assert np.isnan(transform.inverse_transform(np.array([np.nan, 0.0]))[0])


def test_ties_get_their_average_rank():
    values = np.array([1.0] * 50 + [2.0] * 50)
    scores = RankGauss().fit_transform(values)
    # the lower half's mean rank is 0.25, the upper half's 0.75
    np.testing.assert_allclose(scores[:50], ndtri(0.25), atol=0.02)
    np.testing.assert_allclose(scores[50:], ndtri(0.75), atol=0.02)
    np.testing.assert_allclose(RankGauss().fit_transform(np.full(10, 3.0)), 0.0, atol=1e-12)


def test_clipped_tails_are_finite():
    transform = RankGauss().fit(np.arange(100.0))
    scores = transform.transform(np.array([-1e9, 1e9]))
    np.testing.assert_allclose(scores, [ndtri(CLIP), ndtri(1 - CLIP)])


def test_tables_rebuild_the_same_transform(skewed):
    fitted = RankGauss(n_quantiles=200).fit(skewed)
    rebuilt = RankGauss.from_tables(fitted.quantiles_, fitted.references_)
    np.testing.assert_array_equal(rebuilt.transform(skewed[:100]), fitted.transform(skewed[:100]))


def test_unfitted_and_empty_inputs_raise():
    with pytest.raises(ValueError, match="not fitted"):
        RankGauss().transform(np.ones(3))
    with pytest.raises(ValueError, match="no finite"):
        RankGauss().fit(np.full(3, np.nan))
