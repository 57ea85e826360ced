"""Compiled particle-filter kernels against the plain NumPy reference, and their determinism."""

import numba
import numpy as np
import pytest
from scipy import stats

from coopnav.estimation import kernels, reference
from coopnav.estimation._weight_grid import weight_grid
from coopnav.maps import MagneticMap, synthetic_map

N_UAVS = 16
M = 5000
RTOL = 1e-9


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="module")
def field():
    """A 40 km x 24 km synthetic map, room for 16 lanes 1 km apart."""
    return synthetic_map(seed=7, width_km=40, height_km=24, spacing_m=200)


@pytest.fixture(scope="module")
def grid(field):
    return field.kernel_grid()


@pytest.fixture(scope="module")
def padded(field):
    """The same grid as the weight kernels read it."""
    return weight_grid(field).kernel_args()


@pytest.fixture(scope="module")
def cloud(grid):
    """Particles spread like a filter's: Gaussian, a few hundred m, about three positions.

    One centre lies near the map's west edge, so some particles put UAVs off the map.
    """
    rng = np.random.default_rng(3)
    centres = np.array([[8000.0, 3000.0], [20000.0, 4000.0], [300.0, 5000.0]])
    which = rng.integers(0, 3, M)
    px = centres[which, 0] + rng.normal(0, 300, M)
    py = centres[which, 1] + rng.normal(0, 300, M)
    pgamma = rng.normal(0, 0.01, M)
    rel = np.column_stack([rng.normal(0, 400, N_UAVS), 1000.0 * np.arange(N_UAVS)])
    rel[0] = 0.0
    truth = centres[0] + rel
    readings = reference.bilinear(grid.values, grid.x0_m, grid.y0_m, grid.inv_dx, grid.inv_dy,
                                  truth[:, 0], truth[:, 1]) + rng.normal(0, 10, N_UAVS)
    inv_two_sigma2 = 0.5 / rng.uniform(5, 20, N_UAVS) ** 2
    return px, py, np.cos(pgamma), np.sin(pgamma), rel, readings, inv_two_sigma2


def _grid_args(grid):
    return grid.values, grid.x0_m, grid.y0_m, grid.inv_dx, grid.inv_dy


def test_log_likelihood_matches_reference(cloud, grid, padded):
    got = np.empty(M)
    kernels.log_likelihood(*cloud, *padded, got)
    expected = reference.log_likelihood(*cloud, *_grid_args(grid))
    finite = np.isfinite(expected)
    assert 0.5 < finite.mean() < 1.0, "the cloud should put some particles off the map"
    np.testing.assert_array_equal(np.isfinite(got), finite)
    assert np.all(got[~finite] == -np.inf)
    np.testing.assert_allclose(got[finite], expected[finite], rtol=RTOL, atol=0)


def test_nan_reading_is_left_out(cloud, padded):
    px, py, cos_g, sin_g, rel, readings, inv = cloud
    with_nan = readings.copy()
    with_nan[[2, 9]] = np.nan
    keep = np.isfinite(with_nan)
    out = np.empty(M)
    kernels.log_likelihood(px, py, cos_g, sin_g, rel, with_nan, inv, *padded, out)
    fewer = np.empty(M)
    kernels.log_likelihood(px, py, cos_g, sin_g, np.ascontiguousarray(rel[keep]),
                           with_nan[keep], inv[keep], *padded, fewer)
    np.testing.assert_array_equal(out, fewer)


def test_single_uav_without_rotation_is_one_gaussian_term(grid, padded):
    px = np.array([5000.0, 7000.0, -10.0])
    py = np.array([6000.0, 2000.0, 100.0])
    inside = reference.bilinear(*_grid_args(grid), px, py)
    out = np.empty(3)
    kernels.log_likelihood(px, py, np.ones(3), np.zeros(3), np.zeros((1, 2)), np.array([50.0]),
                           np.array([0.005]), *padded, out)
    np.testing.assert_allclose(out[:2], -0.005 * (50.0 - inside[:2]) ** 2, rtol=1e-14)
    assert out[2] == -np.inf


@pytest.mark.parametrize("columns, stride", [(2, 2), (3, 4), (201, 256), (256, 256),
                                             (257, 512)])
def test_weight_grid_pads_rows_to_a_power_of_two(columns, stride):
    values = np.random.default_rng(columns).normal(0.0, 100.0, (6, columns))
    field = MagneticMap(values, 200.0 * np.arange(columns), 200.0 * np.arange(6), 300.0)
    grid = weight_grid(field, np.float32)
    assert field.anomaly_nt.shape[1] == columns == grid.columns
    assert grid.values.shape == (field.anomaly_nt.shape[0], stride) == (6, 1 << grid.shift)
    assert grid.values.dtype == np.float32 and grid.values.flags.c_contiguous
    np.testing.assert_array_equal(grid.values[:, :columns], field.anomaly_nt.astype(np.float32))
    assert np.isnan(grid.values[:, columns:]).all()
    assert weight_grid(field, np.float32) is grid, "made once per map and type, then shared"
    assert weight_grid(field).values.dtype == np.float64


def test_east_and_north_edges_read_the_map_not_the_padding(field, grid, padded):
    # Points on the last column and row, and in the last cell: the padding (NaN) beyond the
    # last column is never read.
    x_last = grid.x0_m + (grid.values.shape[1] - 1) / grid.inv_dx
    y_last = grid.y0_m + (grid.values.shape[0] - 1) / grid.inv_dy
    px = np.array([x_last, x_last, x_last - 50.0, 1000.0])
    py = np.array([y_last, 3000.0, y_last - 70.0, y_last])
    expected = reference.log_likelihood(px, py, np.ones(4), np.zeros(4), np.zeros((1, 2)),
                                        np.array([20.0]), np.array([0.01]), *_grid_args(grid))
    out = np.empty(4)
    kernels.log_likelihood(px, py, np.ones(4), np.zeros(4), np.zeros((1, 2)), np.array([20.0]),
                           np.array([0.01]), *padded, out)
    assert np.isfinite(expected).all()
    np.testing.assert_allclose(out, expected, rtol=1e-14)


def _student_t_args(cloud, nu):
    px, py, cos_g, sin_g, rel, readings, inv_two_sigma2 = cloud
    sigma2 = 0.5 / inv_two_sigma2
    return (px, py, cos_g, sin_g, rel, readings, 1.0 / (nu * sigma2), 0.5 * (nu + 1.0))


@pytest.mark.parametrize("nu", [1.0, 4.0, 30.0])
def test_student_t_log_likelihood_matches_reference(cloud, grid, padded, nu):
    readings = cloud[5].copy()
    readings[[3, 11]] += [400.0, -250.0]  # outliers
    readings[5] = np.nan
    args = _student_t_args((*cloud[:5], readings, cloud[6]), nu)
    got = np.empty(M)
    kernels.log_likelihood_student_t(*args, *padded, got)
    expected = reference.log_likelihood_student_t(*args, *_grid_args(grid))
    finite = np.isfinite(expected)
    assert 0.5 < finite.mean() < 1.0
    np.testing.assert_array_equal(np.isfinite(got), finite)
    assert np.all(got[~finite] == -np.inf)
    np.testing.assert_allclose(got[finite], expected[finite], rtol=RTOL, atol=0)


def test_student_t_is_the_t_density_and_tends_to_the_gaussian(grid, padded):
    px, py = np.array([5000.0, 7000.0]), np.array([6000.0, 2000.0])
    inside = reference.bilinear(*_grid_args(grid), px, py)
    sigma, reading = 10.0, 50.0
    for nu in (3.0, 1e7):
        out = np.empty(2)
        kernels.log_likelihood_student_t(px, py, np.ones(2), np.zeros(2), np.zeros((1, 2)),
                                         np.array([reading]), np.array([1 / (nu * sigma**2)]),
                                         0.5 * (nu + 1), *padded, out)
        density = stats.t.logpdf(reading - inside, nu, scale=sigma)
        constant = stats.t.logpdf(0.0, nu, scale=sigma)
        np.testing.assert_allclose(out, density - constant, rtol=1e-6)
    gaussian = -((reading - inside) ** 2) / (2 * sigma**2)
    np.testing.assert_allclose(out, gaussian, rtol=1e-5)


def _odometry(rng, k_samples):
    speed = 50 + rng.normal(0, 0.3, k_samples)
    yaw_rate = rng.normal(0, 1e-3, k_samples)
    return speed, yaw_rate


KEY = np.uint64(0x0123456789ABCDEF)


@pytest.mark.parametrize("with_gamma", [True, False])
def test_propagate_matches_reference(with_gamma):
    rng = np.random.default_rng(8)
    state = [rng.normal(1e4, 300, M), rng.normal(5e3, 300, M), rng.normal(0, 0.1, M),
             rng.normal(0, 0.01, M)]
    # Unwrapped headings, one beyond the polynomial sine's range.
    state[2][:3] = [1e3, -2.5e5, 3 * kernels.SINCOS_LIMIT]
    speed, yaw_rate = _odometry(rng, 2)
    noise = np.empty((5, M))
    kernels.standard_normals(KEY, noise)
    noise = noise[: 4 + int(with_gamma)]
    expected = reference.propagate(*state, speed, yaw_rate, 0.1, noise, 3.0, 1e-3, 2e-5)
    got = [a.copy() for a in state]
    trig = np.vstack([np.cos(state[2]), np.sin(state[2]), np.cos(state[3]), np.sin(state[3])])
    kernels.propagate(*got, trig, speed, yaw_rate, 0.1, KEY, 3.0, 1e-3, 2e-5, with_gamma)
    for g, e in zip(got, expected, strict=True):
        np.testing.assert_allclose(g, e, rtol=RTOL, atol=0)
    if not with_gamma:
        np.testing.assert_array_equal(got[3], state[3])
    # The kept cosines and sines are those of the new angles.
    angles = np.vstack([got[2], got[2], got[3], got[3]])
    np.testing.assert_allclose(trig[::2], np.cos(angles[::2]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(trig[1::2], np.sin(angles[1::2]), rtol=0, atol=1e-15)


def test_sin_cos_is_within_an_ulp_of_numpy():
    rng = np.random.default_rng(5)
    limit = kernels.SINCOS_LIMIT
    angle = np.concatenate([
        rng.uniform(-4, 4, 100_000), rng.uniform(-1e4, 1e4, 100_000),
        rng.uniform(-limit, limit, 100_000), np.arange(-1000, 1000) * (np.pi / 4),
        [0.0, -0.0, 1e-300, 5e-324, -1e-9, limit, -limit, np.nextafter(limit, np.inf), 1e20],
    ])
    sin_a, cos_a = np.empty_like(angle), np.empty_like(angle)
    kernels.block_sin_cos(angle, sin_a, cos_a)
    np.testing.assert_allclose(sin_a, np.sin(angle), rtol=0, atol=1e-15)
    np.testing.assert_allclose(cos_a, np.cos(angle), rtol=0, atol=1e-15)
    # Below about 1e-8 rad the sine is the angle itself, exactly.
    tiny = np.abs(angle) < 1e-8
    np.testing.assert_array_equal(sin_a[tiny], angle[tiny])
    for special in (np.nan, np.inf, -np.inf):
        kernels.block_sin_cos(np.array([special]), sin_a[:1], cos_a[:1])
        assert np.isnan(sin_a[0]) and np.isnan(cos_a[0])


@pytest.mark.parametrize("rows", [1, 5])
def test_counter_normals_match_the_plain_python_stream(rows):
    # 1500 draws: the wedge (about 1 % of draws) and the tail are both met.
    out = np.empty((rows, 1500 // rows))
    kernels.standard_normals(KEY, out)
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
        kernels.block_normals(KEY, first, rows, row, block)
        expected = np.array([kernels.normal_draw(KEY, (first + q) * rows + row)
                             for q in range(size)])
        np.testing.assert_array_equal(block, expected)


def test_block_normals_take_every_path_of_the_draw():
    """Over 200,000 draws every path of the block's draws occurs: the first try, the
    vectorized wedge test accepting it, the second try after the wedge rejects the first, and
    what is left to the full draw (the tail, a second try rejected); the block equals the
    stream throughout."""
    size = 200_000
    block = np.empty(size)
    kernels.block_normals(KEY, 0, 1, 0, block)
    np.testing.assert_array_equal(block, [kernels.normal_draw(KEY, q) for q in range(size)])
    paths = {"first": 0, "wedge": 0, "second": 0, "tail": 0, "left": 0}
    for q in range(size):
        base = np.uint64(q) * np.uint64(kernels.DRAW_STRIDE)
        bits = np.uint64(kernels._bits(KEY, base, 0))
        z, layer, _, accepted = kernels._ziggurat_try(bits)
        if accepted:
            paths["first"] += 1
            continue
        value = kernels._wedge_or_second_try(KEY, base)
        if np.isnan(value):
            paths["tail" if layer == 0 else "left"] += 1
        else:
            assert value == block[q]
            paths["wedge" if abs(value) == z else "second"] += 1
    assert all(count > 0 for count in paths.values()), paths
    # About 2.8 % of first tries fail (the mean of 1 - x_{i+1} / x_i), and the full draw is
    # left about one draw in a thousand.
    assert 0.02 < 1 - paths["first"] / size < 0.035
    assert paths["tail"] + paths["left"] < 0.002 * size


def test_ziggurat_layers_have_equal_areas():
    x, f = kernels.ZIGGURAT_X, kernels.ZIGGURAT_F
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
    kernels.standard_normals(KEY, out)
    # P(|z| > 3.4426) = 5.76e-4 and P(|z| > 4) = 6.3e-5: counts within 5 sigma of Poisson.
    for edge in (kernels.ZIGGURAT_R, 4.0):
        expected = out.size * 2 * stats.norm.sf(edge)
        assert abs(np.sum(np.abs(out) > edge) - expected) < 5 * np.sqrt(expected)


def test_counter_normals_are_standard_normal_and_uncorrelated():
    out = np.empty((6, 100_000))
    kernels.standard_normals(KEY, out)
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
    kernels.standard_normals(KEY, a)
    kernels.standard_normals(KEY + np.uint64(1), b)
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.1


@pytest.fixture
def restore_threads():
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def test_kernels_are_bit_identical_across_thread_counts(cloud, padded, restore_threads):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        rng = np.random.default_rng(21)
        px, py = (a.copy() for a in cloud[:2])
        pgamma = np.arctan2(cloud[3], cloud[2])
        heading = np.zeros(M)
        trig = np.vstack([np.ones(M), np.zeros(M), cloud[2], cloud[3]])
        for _ in range(5):
            speed, yaw_rate = _odometry(rng, 2)
            kernels.propagate(px, py, heading, pgamma, trig, speed, yaw_rate, 0.1,
                              rng.integers(2**64, dtype=np.uint64), 3.0, 1e-3, 2e-5, True)
        out = np.empty(M)
        kernels.log_likelihood(px, py, trig[2], trig[3], *cloud[4:], *padded, out)
        results.append(np.concatenate([px, py, heading, pgamma, trig.ravel(), out]))
    np.testing.assert_array_equal(results[0], results[1])
