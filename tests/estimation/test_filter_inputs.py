"""A packet's entries as the filters' inputs, and the readings a particle filter weighs by
(chosen as the NumPy mask chooses them)."""

import numpy as np
import pytest

from coopnav.comms import ENTRY_DTYPE
from coopnav.estimation import reference
from coopnav.estimation._filter_inputs import filter_inputs, usable_readings, weighing_inputs
from coopnav.estimation.likelihoods import Gaussian, StudentT


@pytest.mark.parametrize("seed", range(5))
def test_usable_readings_match_the_mask(seed):
    rng = np.random.default_rng(seed)
    n = 12
    rel = rng.normal(0.0, 500.0, (n, 2))
    readings = rng.normal(0.0, 50.0, n)
    sigma = rng.uniform(0.5, 3.0, n)
    rel[rng.random((n, 2)) < 0.15] = np.nan
    rel[rng.random(n) < 0.1, 1] = np.inf
    readings[rng.random(n) < 0.2] = np.nan
    sigma[rng.random(n) < 0.15] = 0.0
    sigma[rng.random(n) < 0.1] = np.nan
    used = np.isfinite(readings) & np.isfinite(rel).all(axis=1) & (sigma > 0)
    got_rel, got_readings, got_sigma, got_uavs = usable_readings(rel, readings, sigma)
    np.testing.assert_array_equal(got_rel, rel[used])
    np.testing.assert_array_equal(got_readings, readings[used])
    np.testing.assert_array_equal(got_sigma, sigma[used])
    np.testing.assert_array_equal(got_uavs, np.flatnonzero(used))
    assert got_rel.flags.c_contiguous


def test_no_usable_reading_gives_empty_arrays():
    rel, readings, sigma, uavs = usable_readings(np.zeros((3, 2)), np.full(3, np.nan),
                                                 np.ones(3))
    assert rel.shape == (0, 2) and readings.shape == (0,) and sigma.shape == (0,)
    assert uavs.shape == (0,)


@pytest.mark.parametrize("likelihood", [Gaussian(), StudentT(4.0), StudentT(0.7)])
def test_weighing_factors_are_the_likelihoods_in_numpy(likelihood):
    """Gaussian ``1 / (2 s^2)`` and Student-t ``1 / (nu s^2)``, ``s`` the scaled sigma, bit
    for bit as NumPy computes them from the usable readings, and as the NumPy backend does."""
    rng = np.random.default_rng(4)
    rel = rng.normal(0.0, 500.0, (9, 2))
    readings = rng.normal(0.0, 50.0, 9)
    sigma = rng.uniform(0.5, 3.0, 9)
    readings[[1, 5]] = np.nan
    sigma[7] = 0.0
    got_rel, got_readings, factors, uavs = weighing_inputs(rel, readings, sigma, 1.7,
                                                           likelihood)
    used_rel, used_readings, used_sigma, used_uavs = usable_readings(rel, readings, sigma)
    np.testing.assert_array_equal(uavs, used_uavs)
    np.testing.assert_array_equal(got_rel, used_rel)
    np.testing.assert_array_equal(got_readings, used_readings)
    scaled = 1.7 * used_sigma
    nu = likelihood.dof
    expected = 0.5 / scaled**2 if isinstance(likelihood, Gaussian) else 1.0 / (nu * scaled**2)
    np.testing.assert_array_equal(factors, expected)
    assert factors.size == 6
    for got, numpy in zip((got_rel, got_readings, factors, uavs),
                          reference.weighing_inputs(rel, readings, sigma, 1.7, likelihood),
                          strict=True):
        np.testing.assert_array_equal(got, numpy)


def entries(rows):
    """Packet entries (uav, partner, speed, yaw rate, range, magnetic), lag 0."""
    out = np.zeros(len(rows), dtype=ENTRY_DTYPE)
    for k, row in enumerate(rows):
        out[k] = (*row, 0)
    return out


def test_filter_inputs_take_held_entries_and_stand_in_odometry():
    """Held entries give their odometry, reading and range; UAVs not held take the newest
    complete packet's odometry and no reading; each pair once (i < j), sigma the larger."""
    latest = entries([(0, -1, 10.0, 0.1, np.nan, 1.0), (1, -1, 11.0, 0.2, np.nan, 2.0),
                      (2, -1, 12.0, 0.3, np.nan, 3.0)])
    held = entries([(2, 0, 22.0, -0.5, 40.0, -7.5), (0, 2, 20.0, 0.25, 40.0, 5.5)])
    speed, yaw_rate, readings, pairs, ranges, sigma = filter_inputs(
        4, latest, held, np.array([0.5, 0.1, 0.8, 0.2]))
    np.testing.assert_array_equal(speed, [20.0, 11.0, 22.0, np.nan])
    np.testing.assert_array_equal(yaw_rate, np.float32([0.25, 0.2, -0.5, np.nan]))
    np.testing.assert_array_equal(readings, [5.5, np.nan, -7.5, np.nan])
    np.testing.assert_array_equal(pairs, [[0, 2]])
    np.testing.assert_array_equal(ranges, [40.0])
    np.testing.assert_array_equal(sigma, [0.8])
    none = filter_inputs(4, latest, held[:0], np.full(4, 0.5))
    np.testing.assert_array_equal(none[0], [10.0, 11.0, 12.0, np.nan])
    assert np.isnan(none[2]).all() and none[3].shape == (0, 2)
