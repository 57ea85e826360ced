"""A refactor keeps the numbers: short trials equal their saved results to 1e-9, or 1e-11 of
a large value (an ESS of hundreds differs in its last bits from one NumPy release to another;
tests/estimation/regression_cases.py), and the NumPy backend gives the compiled one's."""

from __future__ import annotations

import numpy as np
import pytest
from regression_cases import ARRAYS, CASES, SAVED, fly, regression_map


@pytest.fixture(scope="module")
def saved():
    with np.load(SAVED) as data:
        return dict(data)


@pytest.fixture(scope="module")
def navigation_map():
    return regression_map()


def assert_saved(record, saved, name):
    for key in ARRAYS:
        np.testing.assert_allclose(getattr(record, key), saved[f"{name}/{key}"], rtol=1e-11,
                                   atol=1e-9, equal_nan=True, err_msg=f"{name}: {key}")


@pytest.mark.parametrize("name", CASES)
def test_a_short_trial_equals_its_saved_results(name, saved, navigation_map):
    assert_saved(fly(name, navigation_map), saved, name)


@pytest.mark.parametrize("name", ["tracked-4", "per-vehicle-3-student-t", "tracked-4-biases",
                                  "tracked-4-defaults"])
def test_the_numpy_backend_flies_the_same_trial(name, saved, navigation_map):
    assert_saved(fly(name, navigation_map, "filter.backend=numpy"), saved, name)
