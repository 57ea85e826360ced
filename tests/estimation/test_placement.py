"""Placing the group from the tracked UAV's filters, against the rotation written out."""

import math

import numpy as np

from coopnav.estimation._placement import place_group


def test_each_uav_is_the_tracked_estimate_plus_its_rotated_relative_position():
    rng = np.random.default_rng(5)
    n, tracked = 6, 2
    relative = rng.normal(0.0, 500.0, (n, 2))
    relative[tracked] = 0.0
    headings = rng.uniform(-math.pi, math.pi, n)
    estimate = np.array([1000.0, -2000.0, 0.3, 0.05])
    out = np.empty((n, 3))
    place_group(estimate, relative, headings, tracked, out)
    gamma = estimate[3]
    rotation = np.array([[math.cos(gamma), -math.sin(gamma)], [math.sin(gamma), math.cos(gamma)]])
    expected_xy = estimate[:2] + relative @ rotation.T
    others = np.arange(n) != tracked
    np.testing.assert_allclose(out[others, :2], expected_xy[others], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[others, 2], headings[others] + gamma, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out[tracked], estimate[:3])
    # A rotation keeps the group's distances.
    np.testing.assert_allclose(np.linalg.norm(out[0, :2] - out[1, :2]),
                               np.linalg.norm(relative[0] - relative[1]), rtol=1e-12)


def test_without_gamma_the_group_is_translated_and_nan_rows_stay_nan():
    relative = np.array([[0.0, 0.0], [10.0, 20.0], [np.nan, np.nan]])
    headings = np.array([0.1, 0.2, np.nan])
    out = np.empty((3, 3))
    place_group(np.array([5.0, 6.0, 0.7]), relative, headings, 0, out)
    np.testing.assert_array_equal(out[1], [15.0, 26.0, 0.2])
    assert np.isnan(out[2]).all()
    np.testing.assert_array_equal(out[0], [5.0, 6.0, 0.7])
