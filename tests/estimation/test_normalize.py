"""The compiled normalization of a filter update against NumPy: weights, log normalizer, ESS,
weighted means; non-finite log-weights; the same numbers on any number of threads."""

import math

import numba
import numpy as np
import pytest

from coopnav.estimation._normalize import BLOCK, MIN_LOG, block_exp, normalize_in_place
from coopnav.estimation.resampling import effective_sample_size, normalize_log_weights


def test_exp_within_two_ulps_and_zero_below_min_log():
    x = -np.random.default_rng(2).uniform(0.0, 800.0, 100_000)
    x[:4] = [0.0, -0.0, -1e-300, -np.inf]
    out = np.empty_like(x)
    block_exp(x, 0.0, out)
    normal = x > MIN_LOG + 1.0
    expected = np.exp(x[normal])
    assert np.max(np.abs(out[normal] - expected) / np.spacing(expected)) <= 2.0
    assert np.all(out[x < MIN_LOG] == 0.0)
    assert out[0] == out[1] == out[2] == 1.0


@pytest.mark.parametrize("m", [1, 7, BLOCK, 10_000])
@pytest.mark.parametrize("spread", [1e-3, 5.0, 600.0])
def test_matches_numpy(m, spread):
    rng = np.random.default_rng(int(spread * 1000) + m)
    log_w = -1e5 - rng.uniform(0, spread, m)
    log_w[rng.integers(0, m, m // 30)] = -np.inf
    if not np.isfinite(log_w).any():
        log_w[0] = -1e5
    state = rng.normal(100.0, 30.0, (8, m))
    # A prior and an update; the expected figures are those of their sum.
    prior = np.where(np.isfinite(log_w), rng.uniform(-50.0, 0.0, m), 0.0)
    update = log_w - prior
    log_w = prior + update
    weights, log_normalizer = normalize_log_weights(log_w)
    got_log_w, got_weights, means = update.copy(), np.empty(m), np.empty(8)
    got_normalizer, ess = normalize_in_place(prior, got_log_w, got_weights, state, means)
    # Weights below exp(MIN_LOG) of the largest are 0 here, tiny subnormals in NumPy.
    np.testing.assert_allclose(got_weights, weights, rtol=1e-13, atol=1e-300)
    assert got_normalizer == pytest.approx(log_normalizer, rel=1e-15)
    assert ess == pytest.approx(effective_sample_size(weights), rel=1e-12)
    np.testing.assert_allclose(means, state @ weights, rtol=1e-13)
    finite = np.isfinite(log_w)
    np.testing.assert_allclose(got_log_w[finite], log_w[finite] - log_normalizer, rtol=1e-15)
    assert np.all(got_log_w[~finite] == -np.inf)


def test_uniform_log_weights_give_m_and_the_plain_mean():
    m = 5000
    state = np.random.default_rng(4).normal(size=(3, m))
    log_w, weights, means = np.full(m, -3.0), np.empty(m), np.empty(3)
    log_normalizer, ess = normalize_in_place(np.zeros(m), log_w, weights, state, means)
    assert ess == pytest.approx(m, rel=1e-12)
    assert log_normalizer == pytest.approx(-3.0 + math.log(m), rel=1e-14)
    np.testing.assert_allclose(weights, 1.0 / m, rtol=1e-13)
    np.testing.assert_allclose(means, state.mean(axis=1), rtol=1e-11, atol=1e-15)


@pytest.mark.parametrize("log_w, expected", [
    ([-np.inf, -np.inf], -np.inf),
    ([0.0, np.nan], None),
    ([np.inf, 0.0], np.inf),
])
def test_without_a_finite_normalizer_the_log_weights_stay(log_w, expected):
    log_w = np.array(log_w)
    before = log_w.copy()
    log_normalizer, ess = normalize_in_place(np.zeros(2), log_w, np.empty(2), np.zeros((2, 2)),
                                             np.empty(2))
    assert np.isnan(log_normalizer) if expected is None else log_normalizer == expected
    assert ess == 0.0
    np.testing.assert_array_equal(log_w, before)


def test_nan_in_a_later_block_is_found():
    log_w = np.zeros(3 * BLOCK + 5)
    log_w[2 * BLOCK + 3] = np.nan
    log_normalizer, ess = normalize_in_place(np.zeros(log_w.size), log_w, np.empty(log_w.size),
                                             np.zeros((1, log_w.size)), np.empty(1))
    assert math.isnan(log_normalizer) and ess == 0.0


def test_same_numbers_on_one_and_on_all_threads():
    rng = np.random.default_rng(9)
    m = 9 * BLOCK + 17
    log_w = -rng.exponential(3.0, m)
    state = rng.normal(size=(8, m))
    results = []
    threads = numba.get_num_threads()
    try:
        for count in (1, threads):
            numba.set_num_threads(count)
            out = log_w.copy(), np.empty(m), np.empty(8)
            results.append((normalize_in_place(np.zeros(m), *out[:2], state, out[2]), *out))
    finally:
        numba.set_num_threads(threads)
    (first, *arrays_1), (second, *arrays_n) = results
    assert first == second
    for a, b in zip(arrays_1, arrays_n, strict=True):
        np.testing.assert_array_equal(a, b)
