"""The covariance analysis of the EKF's actual error (turn-on biases, mismatched noise)."""

from __future__ import annotations

import numpy as np
import pytest

from coopnav.estimation.dead_reckoning import motion_model
from coopnav.estimation.ekf import RangingEKF, authors_range_sigma, authors_state_noise
from coopnav.metrics import best_fit_rotation

DT_S = 0.2
SIGMA_V, SIGMA_W, SIGMA_R = 0.3, np.deg2rad(0.05), 1.0
PAIRS = np.array([[0, 1], [1, 2], [0, 2]])
START = np.array([[0.0, 0.0, 0.0], [200.0, 600.0, 0.0], [-300.0, -500.0, 0.0]])


def test_with_the_filters_own_noise_and_no_biases_the_error_covariance_is_p():
    ekf = RangingEKF(START, SIGMA_V, SIGMA_W)
    ekf.track_error(SIGMA_V, SIGMA_W, 0.0, 0.0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        ekf.predict_and_update(np.full(3, 50.0), rng.normal(0, 0.01, 3), DT_S, None, PAIRS,
                               rng.uniform(500, 1500, 3), SIGMA_R)
    assert ekf.error_covariance is not None
    np.testing.assert_allclose(ekf.error_covariance[:9, :9], ekf.P, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(ekf.error_covariance[9:, 9:], 0.0)


def test_tracking_the_error_leaves_the_filters_numbers_alone():
    rng = np.random.default_rng(2)
    plain, tracked = RangingEKF(START, SIGMA_V, SIGMA_W), RangingEKF(START, SIGMA_V, SIGMA_W,
                                                                    gate_probability=0.99)
    plain.gate_probability, plain._gate_threshold = 0.99, tracked._gate_threshold
    tracked.track_error(SIGMA_V, SIGMA_W, 0.1, 0.01)
    for step in range(60):
        speed, yaw = np.full(3, 50.0), rng.normal(0, 0.01, 3)
        ranges = np.linalg.norm(plain.x.reshape(-1, 3)[PAIRS[:, 0], :2]
                                - plain.x.reshape(-1, 3)[PAIRS[:, 1], :2], axis=1)
        ranges += rng.normal(0, 1, 3) + (40.0 if step % 10 == 0 else 0.0)
        for ekf in (plain, tracked):
            ekf.predict_and_update(speed, yaw, DT_S, None, PAIRS, ranges, SIGMA_R)
    np.testing.assert_array_equal(plain.x, tracked.x)
    np.testing.assert_array_equal(plain.P, tracked.P)
    assert plain.rejected_ranges == tracked.rejected_ranges > 0


def fly(rng, ekf, bias_fraction, steps=100):
    """One flight of the formation with biased, noisy odometry and noisy ranges, filtered
    with the authors' Q and R; returns the true and the estimated poses at the end."""
    truth = START.copy()
    bias_v = rng.normal(0, bias_fraction * SIGMA_V, 3)
    bias_w = rng.normal(0, bias_fraction * SIGMA_W, 3)
    state_noise = authors_state_noise(np.full(3, SIGMA_V), np.full(3, SIGMA_W), DT_S)
    filter_sigma = authors_range_sigma(SIGMA_R, DT_S)
    for _ in range(steps):
        speed, yaw = np.full(3, 50.0), np.zeros(3)
        truth = motion_model(truth, speed, yaw, DT_S)
        measured_v = speed + bias_v + rng.normal(0, SIGMA_V, 3)
        measured_w = yaw + bias_w + rng.normal(0, SIGMA_W, 3)
        true_ranges = np.linalg.norm(truth[PAIRS[:, 0], :2] - truth[PAIRS[:, 1], :2], axis=1)
        ekf.predict_and_update(measured_v, measured_w, DT_S, state_noise, PAIRS,
                               true_ranges + rng.normal(0, SIGMA_R, 3), filter_sigma, SIGMA_R)
    return truth, ekf.poses


@pytest.mark.parametrize("bias_fraction", [0.0, 0.3])
def test_error_covariance_is_the_spread_of_the_actual_errors(bias_fraction):
    """The authors' mismatched Q and R, and turn-on biases: over independent flights, the
    actual errors' variances and the best-fit rotation's are the analysis's."""
    rng = np.random.default_rng(3)
    errors, angles = [], []
    for _ in range(300):
        ekf = RangingEKF(START, SIGMA_V, SIGMA_W, initial_sigma_xy_m=0.0,
                         initial_sigma_heading_rad=0.0)
        ekf.track_error(SIGMA_V, SIGMA_W, bias_fraction * SIGMA_V, bias_fraction * SIGMA_W)
        truth, estimate = fly(rng, ekf, bias_fraction)
        errors.append((estimate - truth).ravel())
        angle, _ = best_fit_rotation(estimate[None, :, :2], truth[None, :, :2])
        angles.append(angle[0])
    assert ekf.error_covariance is not None
    positions = [0, 1, 3, 4, 6, 7]
    np.testing.assert_allclose(np.var(errors, axis=0, ddof=1)[positions],
                               np.diag(ekf.error_covariance)[positions], rtol=0.3)
    assert np.var(angles) == pytest.approx(ekf.rotation_variance(), rel=0.3)
    # The filter's own covariance says otherwise: it is the authors' model's.
    assert not np.allclose(np.diag(ekf.P)[positions], np.var(errors, axis=0)[positions],
                           rtol=0.5)


def test_dropping_a_uav_drops_its_errors_and_biases():
    ekf = RangingEKF(START, SIGMA_V, SIGMA_W)
    ekf.track_error(SIGMA_V, SIGMA_W, [0.01, 0.02, 0.03], [0.001, 0.002, 0.003])
    rng = np.random.default_rng(4)
    for _ in range(20):
        ekf.predict_and_update(np.full(3, 50.0), np.zeros(3), DT_S, None, PAIRS,
                               rng.uniform(500, 1500, 3), SIGMA_R)
    assert ekf.error_covariance is not None
    before = ekf.error_covariance.copy()
    ekf.drop(1)
    keep = [0, 1, 2, 6, 7, 8, 9, 10, 13, 14]
    np.testing.assert_array_equal(ekf.error_covariance, before[np.ix_(keep, keep)])
    np.testing.assert_allclose(np.diag(ekf.error_covariance)[6:8], [1e-4, 1e-6])
