"""Shared by the filter tests: a small linear-Gaussian case and its exact Kalman update."""

import numpy as np


def kalman(mean, cov, H, y, R):
    """Exact Kalman update."""
    S = H @ cov @ H.T + np.diag(R)
    K = cov @ H.T @ np.linalg.inv(S)
    return mean + K @ (y - H @ mean), (np.eye(mean.size) - K @ H) @ cov


CORRELATED = np.array([[1.0, 0.6, 0.3], [0.6, 1.0, 0.5], [0.3, 0.5, 1.5]])
MEAN = np.array([1.0, -0.5, 2.0])
H = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # observe variables 0 and 2
Y, R = np.array([1.8, 1.2]), np.array([0.5, 0.8])
