"""Resampling schemes: unbiased, low variance where promised, rounding-safe; ESS; log-sum-exp."""

import math

import numpy as np
import pytest

from coopnav.config import FilterConfig, filter_choices, resolve_config
from coopnav.errors import CoopnavError
from coopnav.estimation.resampling import (
    RESAMPLERS,
    effective_sample_size,
    multinomial,
    normalize_log_weights,
    residual,
    stratified,
    systematic,
)

SCHEMES = sorted(RESAMPLERS)
DRAWS = 3000


@pytest.fixture(scope="module")
def weights():
    """20 uneven weights, three of them exactly zero, one large."""
    w = np.random.default_rng(11).dirichlet(np.full(20, 0.7))
    w[[0, 7, 19]] = 0.0
    w[3] += 0.3
    return w / w.sum()


@pytest.fixture(scope="module")
def offspring(weights):
    """Copies of each particle over many draws, per scheme: ``(DRAWS, M)``."""
    m = weights.size
    counts = {}
    for name in SCHEMES:
        rng = np.random.default_rng(5)
        counts[name] = np.array([np.bincount(RESAMPLERS[name](weights, rng), minlength=m)
                                 for _ in range(DRAWS)])
    return counts


@pytest.mark.parametrize("name", SCHEMES)
def test_expected_offspring_is_m_times_weight(name, weights, offspring):
    counts = offspring[name]
    m = weights.size
    assert np.all(counts.sum(axis=1) == m)
    # Multinomial's variance M w (1 - w) bounds the other schemes' (Douc et al., 2005).
    standard_error = np.sqrt(m * weights * (1 - weights) / DRAWS)
    np.testing.assert_array_less(np.abs(counts.mean(axis=0) - m * weights),
                                 5 * standard_error + 1e-12)


@pytest.mark.parametrize("name", SCHEMES)
def test_zero_weight_is_never_an_ancestor(name, weights, offspring):
    assert np.all(offspring[name][:, weights == 0] == 0)


def test_systematic_gives_floor_or_ceil_copies(weights, offspring):
    expected = weights.size * weights
    counts = offspring["systematic"]
    assert np.all(counts >= np.floor(expected)) and np.all(counts <= np.ceil(expected))


def test_stratified_is_within_one_of_floor_ceil_and_below_multinomial_variance(weights,
                                                                               offspring):
    m = weights.size
    counts = offspring["stratified"]
    assert np.all(counts >= np.floor(m * weights) - 1)
    assert np.all(counts <= np.ceil(m * weights) + 1)
    multinomial_variance = m * weights * (1 - weights)
    variance = counts.var(axis=0)
    # Per particle up to sampling noise (a weight of M w = 0.01 is seen ~30 times in DRAWS).
    seen = m * weights > 0.1
    assert np.all(variance[seen] <= 1.2 * multinomial_variance[seen])
    assert variance.sum() < 0.5 * multinomial_variance.sum()


def test_residual_keeps_the_deterministic_copies(weights, offspring):
    m = weights.size
    floor = np.floor(m * weights)
    counts = offspring["residual"]
    assert np.all(counts >= floor)
    assert np.all(counts <= floor + (m - floor.sum()))


def test_multinomial_counts_have_multinomial_variance(weights, offspring):
    m = weights.size
    expected = m * weights * (1 - weights)
    variance = offspring["multinomial"].var(axis=0)
    large = weights > 0.05
    np.testing.assert_allclose(variance[large], expected[large], rtol=0.15)


@pytest.mark.parametrize("name", SCHEMES)
def test_one_hot_weights_copy_that_particle(name):
    w = np.zeros(50)
    w[17] = 1.0
    indices = RESAMPLERS[name](w, np.random.default_rng(0))
    assert indices.shape == (50,) and np.all(indices == 17)


class _HighUniforms:
    """A generator stand-in whose uniforms are all the largest double below 1."""

    value = float(np.nextafter(1.0, 0.0))

    def random(self, size=None):
        return self.value if size is None else np.full(size, self.value)


@pytest.mark.parametrize("name", SCHEMES)
@pytest.mark.parametrize("m", [7, 10_000])
def test_weights_short_of_one_never_give_an_index_out_of_range(name, m):
    w = np.full(m, (1 - 1e-12) / m)
    w[-3:] = 0.0
    for rng in (_HighUniforms(), np.random.default_rng(1)):
        indices = RESAMPLERS[name](w, rng)
        assert indices.shape == (m,)
        assert indices.min() >= 0 and indices.max() < m - 3


@pytest.mark.parametrize("name", SCHEMES)
def test_unnormalized_weights_are_accepted(name):
    w = np.array([1.0, 3.0, 0.0, 4.0])
    indices = RESAMPLERS[name](w * 1e-300, np.random.default_rng(2))
    assert set(indices.tolist()) <= {0, 1, 3}


@pytest.mark.parametrize("bad", [[0.5, -0.1, 0.6], [0.0, 0.0], [0.5, np.nan], []])
def test_invalid_weights_are_refused(bad):
    with pytest.raises(ValueError, match="weights"):
        systematic(np.array(bad, dtype=float), np.random.default_rng(0))


def test_schemes_are_the_config_choices():
    assert set(filter_choices("resampling")) == set(RESAMPLERS)
    assert FilterConfig.model_json_schema()["properties"]["resampling"]["enum"] == list(RESAMPLERS)
    with pytest.raises(CoopnavError, match=r"filter\.resampling: choose one of systematic"):
        resolve_config(overrides=["filter.resampling=bogus"])
    assert {systematic, stratified, residual, multinomial} == set(RESAMPLERS.values())


def test_effective_sample_size_uniform_and_one_hot():
    assert effective_sample_size(np.full(1000, 1e-3)) == pytest.approx(1000)
    one_hot = np.zeros(1000)
    one_hot[4] = 1.0
    assert effective_sample_size(one_hot) == 1.0
    assert effective_sample_size(np.full(10, 7.0)) == pytest.approx(10)


def test_normalize_log_weights_with_huge_negative_values():
    log_w = np.array([-1e6, -1e6 - 1.0, -np.inf, np.nan, -1e6 - 2.0])
    weights, log_normalizer = normalize_log_weights(log_w)
    raw = np.array([1.0, math.exp(-1), 0.0, 0.0, math.exp(-2)])
    np.testing.assert_allclose(weights, raw / raw.sum(), rtol=1e-14)
    assert log_normalizer == pytest.approx(-1e6 + math.log(raw.sum()), rel=1e-15)


def test_normalize_log_weights_without_a_finite_value_is_uniform_and_minus_inf():
    weights, log_normalizer = normalize_log_weights(np.array([-np.inf, np.nan, -np.inf]))
    np.testing.assert_array_equal(weights, np.full(3, 1 / 3))
    assert log_normalizer == -np.inf
