"""The knowability diagnostics: span share and RMSE / spread."""

import numpy as np

from auvplan.da.calibration import knowability, span_share


def test_a_truth_inside_the_members_span_has_share_one_and_outside_zero():
    rng = np.random.default_rng(0)
    members = rng.normal(size=(6, 500))
    mean = members.mean(axis=0)
    inside = mean + 0.7 * (members[1] - mean) - 0.2 * (members[4] - mean)
    share, rmse, spread = span_share(members, inside)
    np.testing.assert_allclose(share, 1.0, atol=1e-9)
    assert rmse > 0 and spread > 0
    anomalies = members - mean
    q, _ = np.linalg.qr(anomalies.T)  # an orthonormal basis of the span
    away = rng.normal(size=500)
    away -= q @ (q.T @ away)
    assert span_share(members, mean + away)[0] < 1e-9


def test_a_random_truth_of_the_members_law_is_calibrated_but_barely_in_a_small_span():
    rng = np.random.default_rng(1)
    members, truth = rng.normal(size=(20, 4000)), rng.normal(size=4000)
    share, rmse, spread = span_share(members, truth)
    assert share < 0.05  # 19 directions of 4000
    assert 0.9 < rmse / spread < 1.15


def test_knowability_of_cubes_skips_land_and_reports_per_layer():
    rng = np.random.default_rng(2)
    members = rng.normal(size=(8, 3, 2, 4, 5))  # member, time, depth, lat, lon
    members[:, :, 1, 0, 0] = np.nan
    truth = members[0].copy()  # a member: in the span of the anomalies (with the mean)
    known = knowability(members, truth)
    np.testing.assert_allclose(known.span_share, 1.0, atol=1e-9)
    assert known.by_layer["span_share"].shape == (2,) and np.allclose(known.by_layer["span_share"], 1.0)
    assert set(known.attrs()) >= {"knowability_span_share", "knowability_rmse_over_spread", "knowability_span_share_by_layer"}
