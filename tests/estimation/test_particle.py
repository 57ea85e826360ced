"""The CML particle filter: it localizes on a map, groups help, it survives divergence."""

import copy
import math
import pickle
from dataclasses import dataclass, replace

import numba
import numpy as np
import pytest

from coopnav.config import FilterConfig
from coopnav.estimation import reference
from coopnav.estimation.dead_reckoning import motion_model
from coopnav.estimation.particle import (
    RESPREAD_MAX_M,
    RESPREAD_MIN_M,
    FilterEvent,
    MagneticParticleFilter,
    ParticleFilterSettings,
)
from coopnav.estimation.resampling import (
    RESAMPLERS,
    effective_sample_size,
    normalize_log_weights,
)
from coopnav.maps import synthetic_map

#: The paper's odometry and magnetometer noise (docs/method.md section 1).
SIGMA_V_MPS = 0.3
SIGMA_YAW_RATE_RPS = math.radians(0.005)
SIGMA_MAG_NT = 10.0
BIAS_FRACTION = 0.1
#: Odometry at 10 Hz, readings at 5 Hz: two odometry samples per radio step.
DT_ODOMETRY_S = 0.1
SAMPLES_PER_STEP = 2
SPEED_MPS = 50.0
FLIGHT_S = 300.0
LANE_SPACING_M = 1000.0
#: The filter's initial heading is off by this much (and told so): without it a 5-minute
#: flight leaves dead reckoning within a few tens of metres and the test would show nothing.
HEADING_ERROR_RAD = math.radians(1.0)
#: The paper's mean errors of one UAV over a 1 h flight (docs/method.md section 6), N = 1 and N = 4.
PAPER_MEAN_ERROR_M = {1: 59.4, 4: 47.8}


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="module")
def field_map(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
        return synthetic_map(seed=3, width_km=30, height_km=10, spacing_m=200)


def settings(particles=2000, **changes):
    return ParticleFilterSettings.from_config(FilterConfig(particles=particles, **changes))


@dataclass
class Flight:
    errors_m: np.ndarray
    dead_reckoning_error_m: float
    events: list

    @property
    def final_error_m(self) -> float:
        """Mean error over the last 20 s: one instant's error swings with the map's texture."""
        return float(self.errors_m[-100:].mean())


def fly(field_map, n_uavs, seed=0):
    """UAV 0 flies east at 50 m/s; UAVs 1.. fly parallel lanes 1 km north of each other.

    The filter gets UAV 0's noisy, biased odometry and every UAV's 10 nT reading each 0.2 s,
    with exact relative positions.
    """
    rng = np.random.default_rng(seed)
    truth = np.array([2000.0, 3500.0, 0.0])
    rel = np.column_stack([np.zeros(n_uavs), LANE_SPACING_M * np.arange(n_uavs)])
    start = truth + np.array([rng.normal(0, 1), rng.normal(0, 1), HEADING_ERROR_RAD])
    pf = MagneticParticleFilter(field_map, settings(), start, 1.0, HEADING_ERROR_RAD,
                                np.random.default_rng(seed + 100), with_gamma=n_uavs > 1)
    bias_v = rng.normal(0, BIAS_FRACTION * SIGMA_V_MPS)
    bias_w = rng.normal(0, BIAS_FRACTION * SIGMA_YAW_RATE_RPS)
    dead_reckoning = start[None, :]
    steps = int(FLIGHT_S / (SAMPLES_PER_STEP * DT_ODOMETRY_S))
    errors = np.empty(steps)
    for k in range(steps):
        speed = SPEED_MPS + bias_v + rng.normal(0, SIGMA_V_MPS, SAMPLES_PER_STEP)
        yaw_rate = bias_w + rng.normal(0, SIGMA_YAW_RATE_RPS, SAMPLES_PER_STEP)
        for i in range(SAMPLES_PER_STEP):
            dead_reckoning = motion_model(dead_reckoning, speed[i:i + 1], yaw_rate[i:i + 1],
                                          DT_ODOMETRY_S)
        truth[0] += SPEED_MPS * SAMPLES_PER_STEP * DT_ODOMETRY_S
        positions = truth[:2] + rel
        readings = (field_map.interpolate(positions[:, 0], positions[:, 1])
                    + rng.normal(0, SIGMA_MAG_NT, n_uavs))
        pf.predict(speed, yaw_rate, DT_ODOMETRY_S, SIGMA_V_MPS, SIGMA_YAW_RATE_RPS)
        pf.update(rel, readings, np.full(n_uavs, SIGMA_MAG_NT), (k + 1) * 0.2)
        estimate = pf.estimate()
        errors[k] = math.hypot(estimate[0] - truth[0], estimate[1] - truth[1])
    dr_error = math.hypot(dead_reckoning[0, 0] - truth[0], dead_reckoning[0, 1] - truth[1])
    return Flight(errors, dr_error, pf.events)


@pytest.fixture(scope="module")
def flights(field_map):
    # One thread: results do not depend on it (tested below), and with 2,000 particles a
    # second thread only adds waits on a busy machine.
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return {n: fly(field_map, n) for n in (1, 4)}
    finally:
        numba.set_num_threads(threads)


def test_lone_uav_localizes_far_better_than_dead_reckoning(flights):
    flight = flights[1]
    assert flight.events == []
    assert flight.dead_reckoning_error_m > 150
    # Seeds 0-9 gave 3-45 m here against dead reckoning's 213-277 m.
    assert flight.final_error_m < PAPER_MEAN_ERROR_M[1]
    assert flight.final_error_m < 0.25 * flight.dead_reckoning_error_m


def test_group_of_four_does_at_least_as_well(flights):
    lone, group = flights[1], flights[4]
    assert group.events == []
    assert group.final_error_m < PAPER_MEAN_ERROR_M[4]
    assert group.final_error_m < 0.25 * group.dead_reckoning_error_m
    # Over the whole flight, where the lone UAV is still converging: 4-16 m against 10-58 m
    # over seeds 0-9 and two maps.
    assert group.errors_m.mean() <= lone.errors_m.mean()


def _filter(field_map, pose=(5000.0, 5000.0, 0.0), sigma_xy_m=1.0, seed=0, **changes):
    return MagneticParticleFilter(field_map, settings(particles=500, **changes),
                                  np.array(pose), sigma_xy_m, 0.01, np.random.default_rng(seed))


def _step(pf, field_map, k, offset_nt=0.0, rel=((0.0, 0.0),)):
    pf.predict([SPEED_MPS] * 2, [0.0, 0.0], DT_ODOMETRY_S, SIGMA_V_MPS, SIGMA_YAW_RATE_RPS)
    rel = np.asarray(rel)
    x, y = pf.estimate()[:2]
    readings = field_map.interpolate(x + rel[:, 0], y + rel[:, 1], outside="clamp") + offset_nt
    pf.update(rel, readings, np.full(len(rel), SIGMA_MAG_NT), k * 0.2)


def _position_sigma_m(pf):
    covariance = pf.covariance()
    return math.sqrt(0.5 * (covariance[0, 0] + covariance[1, 1]))


@pytest.mark.parametrize("clone", [copy.deepcopy, lambda pf: pickle.loads(pickle.dumps(pf))],
                         ids=["deepcopy", "pickle"])
def test_a_copied_filter_goes_on_as_the_original_would_and_alone(field_map, clone):
    pf = _filter(field_map, sigma_xy_m=30.0)
    for k in range(3):
        _step(pf, field_map, k)
    twin = clone(pf)
    before = pf.particles.copy()
    for k in range(3, 8):
        _step(twin, field_map, k)
    np.testing.assert_array_equal(pf.particles, before)  # the original is left alone
    for k in range(3, 8):
        _step(pf, field_map, k)
    np.testing.assert_array_equal(twin.particles, pf.particles)
    np.testing.assert_array_equal(twin.weights, pf.weights)
    np.testing.assert_array_equal(twin.estimate(), pf.estimate())


def test_readings_that_contradict_the_map_are_survived(field_map):
    pf = _filter(field_map, sigma_xy_m=20.0)
    rel = [[0.0, 0.0], [0.0, 1000.0], [0.0, 2000.0]]
    for k in range(20):
        _step(pf, field_map, k, offset_nt=5000.0, rel=rel)
        assert np.all(np.isfinite(pf.estimate())) and np.all(np.isfinite(pf.covariance()))
    assert pf.events and {event.kind for event in pf.events} == {"collapse"}
    assert pf.events[0] == FilterEvent(0.0, "collapse")
    for k in range(20, 30):
        _step(pf, field_map, k, rel=rel)
    assert np.all(np.isfinite(pf.estimate()))


def test_filter_off_the_map_respreads_and_goes_on(field_map):
    pf = _filter(field_map, pose=(-20_000.0, 5000.0, 0.0))
    _step(pf, field_map, 1)
    assert pf.events == [FilterEvent(0.2, "no-likelihood")]
    assert _position_sigma_m(pf) == pytest.approx(RESPREAD_MIN_M, rel=0.1)
    for k in range(2, 8):
        _step(pf, field_map, k)
    assert len(pf.events) == 7
    assert _position_sigma_m(pf) == pytest.approx(RESPREAD_MAX_M, rel=0.1)
    assert np.all(np.isfinite(pf.estimate())) and pf.ess == pf.settings.n_particles


def test_filter_near_the_edge_recovers_after_a_respread(field_map):
    pf = _filter(field_map, pose=(-30.0, 5000.0, 0.0))
    _step(pf, field_map, 1)
    assert [event.kind for event in pf.events] == ["no-likelihood"]
    for k in range(2, 12):
        _step(pf, field_map, k)
    assert len(pf.events) == 1


@pytest.mark.parametrize("heading", [math.pi, -math.pi + 0.01])
def test_circular_mean_across_the_seam(field_map, heading):
    pf = MagneticParticleFilter(field_map, settings(), np.array([5000.0, 5000.0, heading]),
                                1.0, 0.05, np.random.default_rng(4), with_gamma=False)
    wrapped = np.remainder(pf.particles[:, 2] + math.pi, 2 * math.pi) - math.pi
    assert np.any(wrapped > 3.1) and np.any(wrapped < -3.1)
    estimate = pf.estimate()
    assert estimate.shape == (3,) and -math.pi < estimate[2] <= math.pi
    assert abs(math.remainder(estimate[2] - heading, 2 * math.pi)) < 0.005
    assert math.sqrt(pf.covariance()[2, 2]) == pytest.approx(0.05, rel=0.1)


def test_shapes_with_and_without_gamma(field_map):
    with_gamma = _filter(field_map)
    lone = MagneticParticleFilter(field_map, settings(particles=300), [0.0, 0.0, 0.0], 1.0,
                                  0.01, np.random.default_rng(0), with_gamma=False)
    assert with_gamma.particles.shape == (500, 4) and with_gamma.covariance().shape == (4, 4)
    assert with_gamma.state_names == ("x", "y", "heading", "gamma")
    assert lone.particles.shape == (300, 3) and lone.covariance().shape == (3, 3)
    assert lone.estimate().shape == (3,)
    with pytest.raises(ValueError):
        with_gamma.particles[0, 0] = 1.0


def test_gamma_random_walk_per_predict(field_map):
    pf = _filter(field_map, gamma_sigma_deg=0.01)
    for _ in range(100):
        pf.predict([SPEED_MPS], [0.0], DT_ODOMETRY_S, SIGMA_V_MPS, SIGMA_YAW_RATE_RPS)
    assert math.sqrt(pf.covariance()[3, 3]) == pytest.approx(math.radians(0.01) * 10, rel=0.1)


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_every_resampling_scheme_runs_the_filter(field_map, name):
    pf = _filter(field_map, sigma_xy_m=50.0, resampling=name)
    resampled = 0
    for k in range(30):
        _step(pf, field_map, k, rel=[[0.0, 0.0], [0.0, 1000.0]])
        resampled += pf.ess == pf.settings.n_particles
    assert resampled > 0 and pf.events == []
    assert _position_sigma_m(pf) < 50.0


def test_jitter_spreads_copies_after_resampling(field_map):
    plain = _filter(field_map, sigma_xy_m=50.0, resample_threshold=1.0)
    jittered = _filter(field_map, sigma_xy_m=50.0, resample_threshold=1.0, jitter_m=0.5)
    for pf in (plain, jittered):
        _step(pf, field_map, 0, rel=[[0.0, 0.0], [0.0, 1000.0]])
        assert pf.ess == pf.settings.n_particles
    assert np.unique(plain.particles[:, 0]).size < 500
    assert np.unique(jittered.particles[:, 0]).size == 500


def test_weights_and_estimate_against_numpy(field_map):
    # Three updates without resampling: the weights are the normalized product of the
    # likelihoods, by the NumPy twins.
    pf = _filter(field_map, sigma_xy_m=30.0, resample_threshold=0.01)
    grid = field_map.kernel_grid()
    rel = np.array([[0.0, 0.0], [20.0, 1000.0], [-30.0, 2000.0]])
    sigma = pf.settings.likelihood_sigma_scale * SIGMA_MAG_NT
    log_w = np.zeros(500)
    for k in range(3):
        pf.predict([SPEED_MPS] * 2, [0.0, 0.0], DT_ODOMETRY_S, SIGMA_V_MPS,
                   SIGMA_YAW_RATE_RPS)
        x, y, _, gamma = pf.particles.T
        readings = field_map.interpolate(5100.0 + 20.0 * k + rel[:, 0], 5000.0 + rel[:, 1])
        pf.update(rel, readings, SIGMA_MAG_NT, k * 0.2)
        cos_g, sin_g = np.cos(gamma)[:, None], np.sin(gamma)[:, None]
        xj = x[:, None] + cos_g * rel[:, 0] - sin_g * rel[:, 1]
        yj = y[:, None] + sin_g * rel[:, 0] + cos_g * rel[:, 1]
        predicted = reference.bilinear(grid.values, grid.x0_m, grid.y0_m, grid.inv_dx,
                                       grid.inv_dy, xj, yj)
        log_w += -((readings - predicted) ** 2 / (2 * sigma**2)).sum(axis=1)
        weights, _ = normalize_log_weights(log_w)
        np.testing.assert_allclose(pf.weights, weights, rtol=1e-6)
        assert pf.ess == pytest.approx(effective_sample_size(weights), rel=1e-6)
    assert pf.ess < 0.9 * 500 and pf.events == []
    particles = pf.particles
    mean = np.average(particles, axis=0, weights=pf.weights)
    for angle in (2, 3):
        mean[angle] = np.arctan2(np.average(np.sin(particles[:, angle]), weights=pf.weights),
                                 np.average(np.cos(particles[:, angle]), weights=pf.weights))
    np.testing.assert_allclose(pf.estimate(), mean, rtol=1e-12, atol=1e-12)


def test_no_usable_reading_changes_nothing(field_map):
    pf = _filter(field_map)
    before = pf.particles.copy(), pf.weights.copy()
    pf.update([[0.0, 0.0], [np.nan, 0.0]], [np.nan, 100.0], 10.0, 1.0)
    np.testing.assert_array_equal(pf.particles, before[0])
    np.testing.assert_array_equal(pf.weights, before[1])
    assert pf.events == []


@pytest.fixture
def restore_threads():
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def test_one_seed_one_result_whatever_the_thread_count(field_map, restore_threads):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    runs = []
    for threads in (1, 2, 2):
        numba.set_num_threads(threads)
        pf = _filter(field_map, sigma_xy_m=30.0, seed=9, jitter_m=0.2)
        for k in range(15):
            _step(pf, field_map, k, rel=[[0.0, 0.0], [10.0, 1000.0]])
        runs.append(np.concatenate([pf.particles.ravel(), pf.weights]))
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[1], runs[2])


def test_settings_from_config_and_validation():
    s = ParticleFilterSettings.from_config(FilterConfig())
    assert s.n_particles == 10_000 and s.resampling == "systematic"
    assert s.gamma_sigma_rad == 0.0  # none set: the cooperative estimator gives the EKF's
    fixed = ParticleFilterSettings.from_config(FilterConfig(gamma_sigma_deg=0.001))
    assert fixed.gamma_sigma_rad == pytest.approx(math.radians(0.001))
    with pytest.raises(ValueError, match="unknown resampling"):
        replace(s, resampling="bootstrap")
    with pytest.raises(ValueError, match="resample_threshold"):
        replace(s, resample_threshold=0.0)
