import numpy as np
import pytest

from auvplan.da.localize import Taper
from auvplan.da.particle import RESAMPLERS, ess, log_likelihood, lpf_analysis, normalise_log_weights, pf_analysis, regularised, resample
from tests.da.conftest import CORRELATED, MEAN, H, R, Y, kalman


def test_log_weights_do_not_underflow():
    weights = normalise_log_weights(np.array([-1000.0, -1001.0, -2000.0]))
    np.testing.assert_allclose(weights, [1 / (1 + np.exp(-1)), np.exp(-1) / (1 + np.exp(-1)), 0.0], atol=1e-300)
    assert np.isfinite(weights).all()


def test_effective_sample_size():
    assert ess(np.full(10, 0.1)) == pytest.approx(10.0)
    assert ess(np.array([1.0, 0.0, 0.0])) == pytest.approx(1.0)


@pytest.mark.parametrize("method", RESAMPLERS)
def test_resampling_is_unbiased(method):
    weights = np.array([0.5, 0.25, 0.125, 0.0625, 0.0625, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(0)
    draws = 20_000
    counts = np.zeros(weights.size)
    for _ in range(draws):
        chosen = resample(weights, method, rng)
        assert chosen.size == weights.size
        counts += np.bincount(chosen, minlength=weights.size)
    np.testing.assert_allclose(counts / draws, weights.size * weights, atol=0.03)


def test_residual_keeps_the_deterministic_copies():
    weights = np.array([0.55, 0.3, 0.15])
    chosen = resample(weights, "residual", np.random.default_rng(1))
    assert np.sum(chosen == 0) >= 1  # floor(3 · 0.55) = 1 copy at least
    with pytest.raises(ValueError, match="resampling"):
        resample(weights, "lottery", np.random.default_rng(0))


def test_regularisation_noise_has_the_prior_covariance_times_the_bandwidth_squared():
    rng = np.random.default_rng(2)
    X = rng.multivariate_normal([0.0, 1.0, 2.0], [[1.0, 0.8, 0.0], [0.8, 4.0, -1.0], [0.0, -1.0, 0.5]], 8)
    chosen = np.array([0, 0, 0, 3, 3, 5, 6, 7])
    noise = np.stack([regularised(X, chosen, 0.3, rng) - X[chosen] for _ in range(20_000)])  # [draw, N, n]
    prior = np.cov(X.T)
    for member in (0, 5):
        np.testing.assert_allclose(np.cov(noise[:, member].T), 0.09 * prior, atol=0.03 * np.abs(prior).max())
    np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=0.02)
    assert abs(np.corrcoef(noise[:, 0, 0], noise[:, 1, 0])[0, 1]) < 0.03  # members' noises are independent


def test_pf_jitter_is_the_chosen_members_plus_regularisation():
    X = np.random.default_rng(2).normal(size=(50, 4)) * [0.1, 2.0, 1.0, 0.5]
    no_obs = np.zeros((50, 0))
    plain, _ = pf_analysis(X, no_obs, np.zeros(0), np.zeros(0), np.random.default_rng(0))
    jittered, _ = pf_analysis(X, no_obs, np.zeros(0), np.zeros(0), np.random.default_rng(0), jitter_factor=0.5)
    rng = np.random.default_rng(0)
    chosen = resample(np.full(50, 0.02), "systematic", rng)
    np.testing.assert_array_equal(plain, X[chosen])
    np.testing.assert_allclose(jittered, regularised(X, chosen, 0.5, rng), rtol=0, atol=1e-15)


def test_global_pf_matches_the_kalman_filter():
    rng = np.random.default_rng(3)
    X = rng.multivariate_normal(MEAN, CORRELATED, 40_000)
    Xa, effective = pf_analysis(X, X @ H.T, Y, R, rng)
    mean, cov = kalman(MEAN, CORRELATED, H, Y, R)
    np.testing.assert_allclose(Xa.mean(axis=0), mean, atol=0.03)
    np.testing.assert_allclose(np.cov(Xa.T), cov, atol=0.04)
    assert 0 < effective < 40_000


def test_no_observations_keep_every_particle():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(30, 5))
    empty = np.zeros((30, 0))
    weights = normalise_log_weights(log_likelihood(empty, np.zeros(0), np.zeros(0)))
    assert ess(weights) == pytest.approx(30.0)
    Xa, local = lpf_analysis(X, empty, np.zeros(0), np.zeros(0), Taper.from_dense(np.zeros((5, 0))), rng)
    np.testing.assert_array_equal(Xa, X)
    np.testing.assert_array_equal(local, 30.0)


def test_lpf_matches_per_point_kalman_with_a_diagonal_prior():
    rng = np.random.default_rng(5)
    variances = np.array([1.0, 2.0, 0.5])
    X = MEAN + rng.normal(size=(40_000, 3)) * np.sqrt(variances)
    taper = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # each observation reaches its own point only
    Xa, local = lpf_analysis(X, X @ H.T, Y, R, Taper.from_dense(taper), rng)
    for point, o in ((0, 0), (2, 1)):
        mean, cov = kalman(MEAN[[point]], np.diag(variances[[point]]), np.eye(1), Y[[o]], R[[o]])
        assert Xa[:, point].mean() == pytest.approx(mean[0], abs=0.03)
        assert Xa[:, point].var() == pytest.approx(cov[0, 0], abs=0.03)
    np.testing.assert_array_equal(Xa[:, 1], X[:, 1])  # unobserved: the prior, untouched
    assert local[1] == 40_000 and local[0] < 40_000


@pytest.mark.parametrize("method", ["pf", "lpf"])
def test_analysis_tends_to_the_prior_as_the_obs_error_grows(method):
    rng = np.random.default_rng(6)
    X = rng.multivariate_normal(MEAN, CORRELATED, 5000)
    huge = np.full(2, 1e8)
    if method == "pf":
        Xa, effective = pf_analysis(X, X @ H.T, Y, huge, rng)
    else:
        Xa, effective = lpf_analysis(X, X @ H.T, Y, huge, Taper.from_dense(np.ones((3, 2))), rng)
    np.testing.assert_allclose(Xa.mean(axis=0), X.mean(axis=0), atol=1e-6)
    assert np.min(effective) > 4999
