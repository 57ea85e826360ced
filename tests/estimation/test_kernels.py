"""Compiled particle-filter kernels against the plain NumPy reference (the ``numpy`` backend),
and their determinism."""

import numba
import numpy as np
import pytest
from scipy import stats

from coopnav.estimation import _vector_math, kernels, reference
from coopnav.estimation._weight_grid import weight_grid
from coopnav.estimation.likelihoods import LIKELIHOODS
from coopnav.estimation.offsets import no_offsets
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


GAUSSIAN = LIKELIHOODS["gaussian"]
STUDENT_T = LIKELIHOODS["student-t"]


def _grid_args(grid):
    return grid.values, grid.x0_m, grid.y0_m, grid.inv_dx, grid.inv_dy


def weigh(module, likelihood, dof, args, padded):
    """``module.log_likelihood`` (kernels or reference) of ``likelihood`` on ``args``
    (x, y, cos and sin of gamma, relative positions, readings, factors)."""
    out = np.empty(args[0].size)
    module.log_likelihood(likelihood.parameters(dof), likelihood.scale(dof), *args,
                          *no_offsets(args[0].size, args[5].size), *padded, out)
    return out


def test_log_likelihood_matches_reference(cloud, grid, padded):
    got = weigh(kernels, GAUSSIAN, 1.0, cloud, padded)
    expected = weigh(reference, GAUSSIAN, 1.0, cloud, padded)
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
    out = weigh(kernels, GAUSSIAN, 1.0, (px, py, cos_g, sin_g, rel, with_nan, inv), padded)
    fewer = weigh(kernels, GAUSSIAN, 1.0, (px, py, cos_g, sin_g, np.ascontiguousarray(rel[keep]),
                                          with_nan[keep], inv[keep]), padded)
    np.testing.assert_array_equal(out, fewer)


def test_single_uav_without_rotation_is_one_gaussian_term(grid, padded):
    px = np.array([5000.0, 7000.0, -10.0])
    py = np.array([6000.0, 2000.0, 100.0])
    inside = reference.bilinear(*_grid_args(grid), px, py)
    out = weigh(kernels, GAUSSIAN, 1.0, (px, py, np.ones(3), np.zeros(3), np.zeros((1, 2)),
                                         np.array([50.0]), np.array([0.005])), padded)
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
    args = (px, py, np.ones(4), np.zeros(4), np.zeros((1, 2)), np.array([20.0]),
            np.array([0.01]))
    expected = weigh(reference, GAUSSIAN, 1.0, args, padded)
    out = weigh(kernels, GAUSSIAN, 1.0, args, padded)
    assert np.isfinite(expected).all()
    np.testing.assert_allclose(expected, -0.01 * (20.0 - reference.bilinear(
        *_grid_args(grid), px, py)) ** 2, rtol=1e-14)
    np.testing.assert_allclose(out, expected, rtol=1e-14)


def _student_t_args(cloud, nu):
    px, py, cos_g, sin_g, rel, readings, inv_two_sigma2 = cloud
    sigma2 = 0.5 / inv_two_sigma2
    return (px, py, cos_g, sin_g, rel, readings, 1.0 / (nu * sigma2))


@pytest.mark.parametrize("nu", [1.0, 4.0, 30.0])
def test_student_t_log_likelihood_matches_reference(cloud, grid, padded, nu):
    readings = cloud[5].copy()
    readings[[3, 11]] += [400.0, -250.0]  # outliers
    readings[5] = np.nan
    args = _student_t_args((*cloud[:5], readings, cloud[6]), nu)
    got = weigh(kernels, STUDENT_T, nu, args, padded)
    expected = weigh(reference, STUDENT_T, nu, args, padded)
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
        factor = STUDENT_T.factor(sigma, nu)
        assert factor == pytest.approx(1 / (nu * sigma**2), rel=1e-15)
        out = weigh(kernels, STUDENT_T, nu, (px, py, np.ones(2), np.zeros(2), np.zeros((1, 2)),
                                             np.array([reading]), np.array([factor])), padded)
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


def no_biases() -> tuple:
    """The bias and regime arguments of ``propagate`` for a filter without bias states and
    with one noise."""
    return np.zeros(M), np.zeros(M), 0.0, 0.0, False, np.zeros(M), 1.0, 0.0, 0.0, False


@pytest.mark.parametrize("with_regimes", [False, True])
@pytest.mark.parametrize("with_biases", [False, True])
@pytest.mark.parametrize("with_gamma", [True, False])
def test_propagate_matches_reference(with_gamma, with_biases, with_regimes):
    rng = np.random.default_rng(8)
    state = [rng.normal(1e4, 300, M), rng.normal(5e3, 300, M), rng.normal(0, 0.1, M),
             rng.normal(0, 0.01, M)]
    biases = [rng.normal(0, 0.05, M), rng.normal(0, 1e-4, M)] if with_biases else \
        [np.zeros(M), np.zeros(M)]
    wide = (rng.random(M) < 0.3).astype(float)
    # Unwrapped headings, one beyond the polynomial sine's range.
    state[2][:3] = [1e3, -2.5e5, 3 * _vector_math.SINCOS_LIMIT]
    speed, yaw_rate = _odometry(rng, 2)
    moved = {}
    for module in (kernels, reference):
        rows = [a.copy() for a in state + biases + [wide]]
        trig = np.vstack([np.cos(state[2]), np.sin(state[2]), np.cos(state[3]),
                          np.sin(state[3])])
        module.propagate(*rows[:4], trig, speed, yaw_rate, 0.1, KEY, 3.0, 1e-3, 2e-5,
                         with_gamma, rows[4], rows[5], 1e-3, 1e-6, with_biases, rows[6], 5.0,
                         0.2, 0.4, with_regimes)
        moved[module] = rows, trig
    (got, trig), (expected, expected_trig) = moved[kernels], moved[reference]
    for g, e in zip(got, expected, strict=True):
        np.testing.assert_allclose(g, e, rtol=RTOL, atol=1e-18)
    assert not np.array_equal(got[0], state[0])
    if not with_gamma:
        np.testing.assert_array_equal(got[3], state[3])
        np.testing.assert_array_equal(expected[3], state[3])
    # The biases walk only when the filter has them.
    assert np.array_equal(got[4], biases[0]) != with_biases
    # The regimes switch only when the filter has two, and stay 0 or 1.
    assert np.array_equal(got[6], wide) != with_regimes
    assert set(np.unique(got[6])) <= {0.0, 1.0}
    # The kept cosines and sines are those of the new angles.
    angles = np.vstack([got[2], got[2], got[3], got[3]])
    np.testing.assert_allclose(trig[::2], np.cos(angles[::2]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(trig[1::2], np.sin(angles[1::2]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(trig, expected_trig, rtol=0, atol=1e-12)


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
                              rng.integers(2**64, dtype=np.uint64), 3.0, 1e-3, 2e-5, True,
                              *no_biases())
        out = weigh(kernels, GAUSSIAN, 1.0, (px, py, trig[2], trig[3], *cloud[4:]), padded)
        results.append(np.concatenate([px, py, heading, pgamma, trig.ravel(), out]))
    np.testing.assert_array_equal(results[0], results[1])
