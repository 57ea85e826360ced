"""The readings a particle filter weighs by: chosen as the NumPy mask chooses them."""

import numpy as np
import pytest

from coopnav.estimation._filter_inputs import usable_readings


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
    got_rel, got_readings, got_sigma = usable_readings(rel, readings, sigma)
    np.testing.assert_array_equal(got_rel, rel[used])
    np.testing.assert_array_equal(got_readings, readings[used])
    np.testing.assert_array_equal(got_sigma, sigma[used])
    assert got_rel.flags.c_contiguous


def test_no_usable_reading_gives_empty_arrays():
    rel, readings, sigma = usable_readings(np.zeros((3, 2)), np.full(3, np.nan), np.ones(3))
    assert rel.shape == (0, 2) and readings.shape == (0,) and sigma.shape == (0,)
