"""The information score's fidelity in a linear-Gaussian case (issue #22): without localisation and with
exact ensemble tables, the predicted variance reduction of a *set* of samples must be the Kalman
filter's, ``trace(P Hᵀ (H P Hᵀ + R)⁻¹ H P)`` with ``P`` the ensemble's covariance."""

import numpy as np
import pytest
import xarray as xr

from auvplan.da.serial import SerialEnsemble
from auvplan.env.grid import FieldGrid
from auvplan.env.info import InfoSettings, InfoTables, SampleMemory, info_variables
from tests.env.conftest import make_field

N_MEMBERS, OBS_ERROR = 8, 0.1
# (layer, row, column) at frame 0: two neighbours, one a layer down, a repeat of the first, one far away
CELLS = np.array([[2, 5, 5], [2, 5, 7], [3, 6, 6], [2, 5, 5], [7, 15, 25]])


@pytest.fixture(scope="module")
def case():
    """A field with exact, unlocalised tables of a smooth random ensemble, its members and the truth (member 0's twin)."""
    field = make_field()
    rng = np.random.default_rng(3)
    shape = (N_MEMBERS,) + field.temp.shape
    members = 25.0 + 0.1 * rng.normal(size=shape).cumsum(axis=3).cumsum(axis=4) + rng.normal(size=(N_MEMBERS, 1, 1, 1, 1))
    ensemble = xr.DataArray(members, dims=("member",) + field.temp.dims, coords={d: field[d] for d in field.temp.dims})
    unlocalised = InfoSettings(localization_km=1e5, localization_m=1e6, obs_error=OBS_ERROR, modes=N_MEMBERS - 1)
    truth = members.mean(axis=0) + 1.3 * (members[1] - members.mean(axis=0))  # inside the ensemble's span
    return field.assign(info_variables(ensemble, field, unlocalised)), members, truth


def kalman(members: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """The Kalman filter's drop of the summed variance and of the mean's squared error, samples ``CELLS`` at frame 0 of the truth."""
    X = members.reshape(members.shape[0], -1)
    A = ((X - X.mean(axis=0)) / np.sqrt(X.shape[0] - 1)).T  # [n, N]: P = A Aᵀ
    rows = np.ravel_multi_index((np.zeros(len(CELLS), int), *CELLS.T), members.shape[1:])
    HA = A[rows]
    S = HA @ HA.T + OBS_ERROR**2 * np.eye(len(CELLS))
    variance = np.trace(np.linalg.solve(S, HA @ (A.T @ A) @ HA.T))
    error = X.mean(axis=0) - truth.ravel()
    increment = A @ (HA.T @ np.linalg.solve(S, -error[rows]))
    return float(variance), float((error**2).sum() - ((error + increment) ** 2).sum())


def test_the_serial_update_of_a_sample_set_is_the_kalman_filters(case):
    field, members, truth = case
    expected_variance, expected_error = kalman(members, truth)
    ensemble = SerialEnsemble(members, field.lon.values, field.lat.values, field.depth.values, np.inf, np.inf, OBS_ERROR, truth)
    variance = error = 0.0
    for cell in CELLS:
        variance += ensemble.variance_drop(cell[None], 0)[0]
        error += ensemble.error_drop(cell[None], 0)[0]
        ensemble.assimilate(cell, 0)
    assert variance == pytest.approx(expected_variance, rel=1e-6)
    assert error == pytest.approx(expected_error, rel=1e-5)


def r_info_of(field: xr.Dataset, cells: np.ndarray) -> float:
    """The sum of the environment's ``r_info`` (°C², before ``info_scale``) of samples at ``cells`` taken in turn at frame 0."""
    memory = SampleMemory(InfoTables.from_field(field), FieldGrid.from_field(field), 1, len(cells))
    total = 0.0
    for cell in cells:
        where, anomaly, index = memory.locate(cell[::-1].astype(float)[None, None], 0)  # index position (x, y, z)
        total += float(memory.reward(where, anomaly, index)[0, 0])
        memory.add(where[:, 0], anomaly[:, 0])
    return total


def test_r_info_of_one_sample_is_the_kalman_filters(case):
    field, members, truth = case
    one = CELLS[:1]
    X = members.reshape(N_MEMBERS, -1)
    A = ((X - X.mean(axis=0)) / np.sqrt(N_MEMBERS - 1)).T
    h = A[np.ravel_multi_index((0, *one[0]), members.shape[1:])]
    assert r_info_of(field, one) == pytest.approx(float(h @ (A.T @ A) @ h / (h @ h + OBS_ERROR**2)), rel=1e-5)


def test_r_info_of_a_sample_set_is_the_kalman_filters(case):
    field, members, truth = case
    assert r_info_of(field, CELLS) == pytest.approx(kalman(members, truth)[0], rel=1e-3)
