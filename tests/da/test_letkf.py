import numpy as np
import pytest

from auvplan.da.letkf import letkf_analysis
from auvplan.da.localize import Taper, gaspari_cohn, ocean_taper
from auvplan.da.lorenz96 import twin
from auvplan.ocean.model import OceanGrid
from tests.da.conftest import CORRELATED, MEAN, H, R, Y, kalman


def test_letkf_without_localisation_is_the_kalman_update_of_its_ensemble():
    rng = np.random.default_rng(0)
    X = rng.multivariate_normal(MEAN, CORRELATED, 500)
    Xa = letkf_analysis(X, X @ H.T, Y, R, Taper.from_dense(np.ones((3, 2))))
    sample_mean, sample_cov = X.mean(axis=0), np.cov(X.T)
    mean, cov = kalman(sample_mean, sample_cov, H, Y, R)
    np.testing.assert_allclose(Xa.mean(axis=0), mean, atol=1e-10)  # exact for the sample statistics
    np.testing.assert_allclose(np.cov(Xa.T), cov, atol=1e-10)
    true_mean, true_cov = kalman(MEAN, CORRELATED, H, Y, R)
    np.testing.assert_allclose(Xa.mean(axis=0), true_mean, atol=0.12)  # and close to the exact filter
    np.testing.assert_allclose(np.cov(Xa.T), true_cov, atol=0.15)


def test_letkf_tends_to_the_prior_and_leaves_unreached_points():
    rng = np.random.default_rng(1)
    X = rng.multivariate_normal(MEAN, CORRELATED, 50)
    Xa = letkf_analysis(X, X @ H.T, Y, np.full(2, 1e9), Taper.from_dense(np.ones((3, 2))))
    np.testing.assert_allclose(Xa, X, atol=1e-6)
    taper = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_array_equal(letkf_analysis(X, X @ H.T, Y, R, Taper.from_dense(taper))[:, 1], X[:, 1])


def test_gaspari_cohn():
    np.testing.assert_allclose(gaspari_cohn(np.array([0.0, 50.0, 100.0, 150.0]), 100.0), [1.0, 0.2083333, 0.0, 0.0], atol=1e-6)
    water = np.ones((2, 1, 1), bool)  # one column, at 0 and 500 m
    one = np.array([112.0]), np.array([15.0])
    taper = ocean_taper(OceanGrid(*one, np.array([0.0, 500.0]), water), *one, np.array([0.0]), 50.0, 100.0)
    np.testing.assert_array_equal(taper.points, [0])
    np.testing.assert_allclose(taper.weights.toarray(), [[1.0]])


@pytest.mark.slow
def test_lorenz96_letkf_reaches_the_community_benchmark():
    # DAPPER's LETKF with N = 10 on Lorenz-96 (all variables observed, R = I): about 0.2
    assert twin("letkf", 10, cycles=1000, spinup=200) < 0.25
