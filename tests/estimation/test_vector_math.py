"""The particle filter's vectorized numerics (coopnav.estimation._vector_math): the
counter-based normal stream against its plain-Python and NumPy versions, its distribution,
and the polynomial sine and cosine."""

import numpy as np
import pytest
from scipy import stats

from coopnav.estimation import _vector_math, reference

KEY = np.uint64(0x0123456789ABCDEF)


def test_sin_cos_is_within_an_ulp_of_numpy():
    rng = np.random.default_rng(5)
    limit = _vector_math.SINCOS_LIMIT
    angle = np.concatenate([
        rng.uniform(-4, 4, 100_000), rng.uniform(-1e4, 1e4, 100_000),
        rng.uniform(-limit, limit, 100_000), np.arange(-1000, 1000) * (np.pi / 4),
        [0.0, -0.0, 1e-300, 5e-324, -1e-9, limit, -limit, np.nextafter(limit, np.inf), 1e20],
    ])
    sin_a, cos_a = np.empty_like(angle), np.empty_like(angle)
    _vector_math.block_sin_cos(angle, sin_a, cos_a)
    np.testing.assert_allclose(sin_a, np.sin(angle), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cos_a, np.cos(angle), rtol=0, atol=1e-15)
    # Below about 1e-8 rad the sine is the angle itself, exactly.
    tiny = np.abs(angle) < 1e-8
    np.testing.assert_array_equal(sin_a[tiny], angle[tiny])
    for special in (np.nan, np.inf, -np.inf):
        _vector_math.block_sin_cos(np.array([special]), sin_a[:1], cos_a[:1])
        assert np.isnan(sin_a[0]) and np.isnan(cos_a[0])


@pytest.mark.parametrize("rows", [1, 5])
def test_counter_normals_match_the_plain_python_stream(rows):
    # 1500 draws: the wedge (about 1 % of draws) and the tail are both met.
    out = np.empty((rows, 1500 // rows))
    _vector_math.standard_normals(KEY, out)
    expected = reference.standard_normals(int(KEY), rows, 1500 // rows)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("first", "size"), [(0, 512), (1536, 512), (9_999_488, 512), (7, 37)])
def test_block_normals_are_the_streams_draws_bit_for_bit(first, size):
    """The propagation's block draws (first tries vectorized, counters stepped by addition)
    are the counter stream's draws ``(first + q) rows + row`` exactly, rejected first tries
    included."""
    rows = 5
    for row in range(rows):
        block = np.empty(size)
        _vector_math.block_normals(KEY, first, rows, row, block)
        expected = np.array([_vector_math.normal_draw(KEY, (first + q) * rows + row)
                             for q in range(size)])
        np.testing.assert_array_equal(block, expected)


def test_block_normals_take_both_paths_of_the_draw():
    """Over 200,000 draws the block's draws are the stream's, whether the first try is
    accepted in the vectorized loop (about 97.2 %) or the full draw is taken (the wedge test,
    a second try, the tail)."""
    size = 200_000
    block = np.empty(size)
    _vector_math.block_normals(KEY, 0, 1, 0, block)
    np.testing.assert_array_equal(block, [_vector_math.normal_draw(KEY, q) for q in range(size)])
    rejected = 0
    tail = 0
    for q in range(size):
        base = np.uint64(q) * np.uint64(_vector_math.DRAW_STRIDE)
        bits = np.uint64(_vector_math._bits(KEY, base, 0))
        _, layer, _, accepted = _vector_math._ziggurat_try(bits)
        rejected += not accepted
        tail += (not accepted) and layer == 0
    # About 2.8 % of first tries fail (the mean of 1 - x_{i+1} / x_i), a few in the tail.
    assert 0.02 < rejected / size < 0.035
    assert 0 < tail < 0.002 * size


def test_ziggurat_layers_have_equal_areas():
    x, f = _vector_math.ZIGGURAT_X, _vector_math.ZIGGURAT_F
    areas = x[1:-1] * (f[2:] - f[1:-1])
    v = x[0] * f[1]
    np.testing.assert_allclose(areas, v, rtol=1e-6)
    # The base layer is the rectangle under f(r) plus the tail beyond r.
    tail = np.sqrt(2 * np.pi) * stats.norm.sf(x[1])
    assert v == pytest.approx(x[1] * f[1] + tail, rel=1e-9)
    # Together the layers cover the half-normal's area sqrt(pi / 2), with little to spare.
    assert np.sqrt(np.pi / 2) < 128 * v < 1.02 * np.sqrt(np.pi / 2)


def test_counter_normals_have_normal_tails():
    out = np.empty((1, 2_000_000))
    _vector_math.standard_normals(KEY, out)
    # P(|z| > 3.4426) = 5.76e-4 and P(|z| > 4) = 6.3e-5: counts within 5 sigma of Poisson.
    for edge in (_vector_math.ZIGGURAT_R, 4.0):
        expected = out.size * 2 * stats.norm.sf(edge)
        assert abs(np.sum(np.abs(out) > edge) - expected) < 5 * np.sqrt(expected)


def test_counter_normals_are_standard_normal_and_uncorrelated():
    out = np.empty((6, 100_000))
    _vector_math.standard_normals(KEY, out)
    draws = out.ravel()
    # Kolmogorov-Smirnov against N(0, 1): at 6e5 draws a wrong distribution fails at once.
    assert stats.kstest(draws, "norm").pvalue > 1e-3
    assert abs(draws.mean()) < 5 / np.sqrt(draws.size)
    assert abs(draws.var() - 1) < 5 * np.sqrt(2 / draws.size)
    # Rows (a pair's two components, and neighbouring pairs) and neighbouring particles.
    correlations = np.corrcoef(out)[np.triu_indices(6, 1)]
    assert np.abs(correlations).max() < 5 / np.sqrt(out.shape[1])
    lagged = np.corrcoef(out[0, :-1], out[0, 1:])[0, 1]
    assert abs(lagged) < 5 / np.sqrt(out.shape[1])


def test_counter_normals_differ_between_keys():
    a, b = np.empty((2, 1000)), np.empty((2, 1000))
    _vector_math.standard_normals(KEY, a)
    _vector_math.standard_normals(KEY + np.uint64(1), b)
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.1
