"""The group's posterior Cramer-Rao bound against independent references: a Kalman filter on a
linear-Gaussian model, a dense recursion with numerical Jacobians, monotonicity in the
information, and dead reckoning's Monte Carlo error where there is nothing else."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from coopnav.bounds import UAV_STATES, Flight, Noise, group_bound, uav_transition
from coopnav.config import resolve_config
from coopnav.estimation import motion
from coopnav.maps import MagneticMap
from coopnav.metrics import position_errors_m, summarize
from coopnav.simulation import run_trial

pytestmark = pytest.mark.usefixtures("one_numba_thread")


def planar_map(a: float, b: float) -> MagneticMap:
    """``m = a x + b y`` on a 20 km square: its bilinear interpolant is the plane exactly."""
    x = np.arange(0.0, 20_000.0, 500.0)
    y = np.arange(-10_000.0, 10_000.0, 500.0)
    return MagneticMap(a * x[None, :] + b * y[:, None], x, y, altitude_m=300.0, source="plane")


def noise(n: int, sigma_w: float = 1e-4, bias_w: float = 1e-5, sigma_mag: float = 10.0,
          sigma_range: float = 1.0) -> Noise:
    return Noise(sigma_v_mps=np.full(n, 0.3), sigma_yaw_rate_rps=np.full(n, sigma_w),
                 bias_v_sigma_mps=np.full(n, 0.03), bias_yaw_rate_sigma_rps=np.full(n, bias_w),
                 sigma_range_m=np.full(n, sigma_range), sigma_mag_nt=np.full(n, sigma_mag),
                 start_sigma_m=1.0)


def straight_flight(n: int, steps: int, radio_every: int = 2, dt: float = 0.1,
                    speed: float = 50.0) -> Flight:
    """``n`` UAVs flying east on lanes 1 km apart, ranging in pairs (0, 1), (2, 3), ... at
    every radio step, every magnetometer read."""
    truth = np.zeros((steps + 1, n, 3))
    truth[:, :, 0] = 1000.0 + speed * dt * np.arange(steps + 1)[:, None]
    truth[:, :, 1] = 1000.0 * np.arange(n)[None, :]
    radio = np.arange(radio_every, steps + 1, radio_every)
    partner = np.full((radio.size, n), -1)
    for i in range(0, n - 1, 2):
        partner[:, i], partner[:, i + 1] = i + 1, i
    return Flight(dt_s=dt, truth=truth, speed_mps=np.full((steps, n), speed),
                  yaw_rate_rps=np.zeros((steps, n)), radio_step_k=radio, partner=partner,
                  ranged=partner >= 0, read=np.ones((radio.size, n), dtype=bool))


def test_linear_gaussian_case_equals_a_kalman_filter():
    """Straight flight, known headings (no yaw-rate noise or bias), planar map: the model is
    linear in (x, y, speed bias) and the bound is the Kalman filter's covariance."""
    n, steps, dt, a, b = 2, 400, 0.1, 0.02, -0.035
    flight = straight_flight(n, steps, dt=dt)
    sensors = noise(n, sigma_w=0.0, bias_w=0.0)
    bound = group_bound(flight, sensors, planar_map(a, b))
    # The test's own filter on (x_i, y_i, b_v,i): x_k = x_k-1 + dt (v_m - b_v - n_v).
    F = np.eye(3 * n)
    G = np.zeros((3 * n, n))
    for i in range(n):
        F[3 * i, 3 * i + 2] = -dt
        G[3 * i, i] = -dt
    Q = G @ np.diag(sensors.sigma_v_mps**2) @ G.T
    P = np.diag(np.tile([1.0, 1.0, 0.03**2], n))
    rows = {int(k): r for r, k in enumerate(flight.radio_step_k)}
    expected = [np.sqrt(P[0, 0] + P[1, 1])]
    for k in range(1, steps + 1):
        P = F @ P @ F.T + Q
        if k in rows:
            H = np.zeros((n + 1, 3 * n))
            for i in range(n):
                H[i, 3 * i:3 * i + 2] = a, b
            unit = flight.truth[k, 0, :2] - flight.truth[k, 1, :2]
            unit /= np.linalg.norm(unit)
            H[n, 0:2], H[n, 3:5] = unit, -unit
            R = np.diag([100.0] * n + [1.0])
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
            P = (np.eye(3 * n) - K @ H) @ P
        expected.append(np.sqrt(P[0, 0] + P[1, 1]))
    np.testing.assert_allclose(bound.position_sigma_m[:, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(bound.heading_sigma_rad, 0.0, atol=0.0)


def numerical_transition(pose: np.ndarray, speed: float, yaw_rate: float, dt: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of eq. 6 in (x, y, heading, b_v, b_w), with the measured odometry
    ``v + b_v``, ``w + b_w`` at biases 0, and in the odometry noise."""
    def step(state: np.ndarray, noise_v: float = 0.0, noise_w: float = 0.0) -> np.ndarray:
        x, y, h = motion.step_arrays(state[0], state[1], state[2],
                                     speed - state[3] - noise_v, yaw_rate - state[4] - noise_w,
                                     dt)
        return np.array([x, y, h, state[3], state[4]], dtype=np.float64)

    state = np.array([*pose, 0.0, 0.0])
    F, G = np.zeros((5, 5)), np.zeros((5, 2))
    for j, h in enumerate([1e-3, 1e-3, 1e-7, 1e-5, 1e-7]):
        bump = np.zeros(5)
        bump[j] = h
        F[:, j] = (step(state + bump) - step(state - bump)) / (2 * h)
    h_v, h_w = 1e-5, 1e-7
    G[:, 0] = (step(state, noise_v=h_v) - step(state, noise_v=-h_v)) / (2 * h_v)
    G[:, 1] = (step(state, noise_w=h_w) - step(state, noise_w=-h_w)) / (2 * h_w)
    return F, G


@pytest.fixture(scope="module")
def one_uav_flight(nav_map):
    config = resolve_config(overrides=["scenario.n_uavs=1", "scenario.duration_s=300",
                                       "estimator=dead-reckoning", "output.bound=false"])
    return config, Flight.from_record(run_trial(config, 5, nav_map))


def test_one_uav_matches_a_dense_recursion_with_numerical_jacobians(one_uav_flight, nav_map):
    config, flight = one_uav_flight
    sensors = Noise.from_config(config)
    bound = group_bound(flight, sensors, nav_map)
    P = np.diag([1.0, 1.0, 0.0, sensors.bias_v_sigma_mps[0]**2,
                 sensors.bias_yaw_rate_sigma_rps[0]**2])
    odometry = np.diag([sensors.sigma_v_mps[0]**2, sensors.sigma_yaw_rate_rps[0]**2])
    rows = {int(k): r for r, k in enumerate(flight.radio_step_k)}
    expected = [np.sqrt(P[0, 0] + P[1, 1])]
    for k in range(1, flight.speed_mps.shape[0] + 1):
        F, G = numerical_transition(flight.truth[k - 1, 0], flight.speed_mps[k - 1, 0],
                                    flight.yaw_rate_rps[k - 1, 0], flight.dt_s)
        P = F @ P @ F.T + G @ odometry @ G.T
        r = rows.get(k)
        if r is not None and flight.read[r, 0]:
            gx, gy = nav_map.gradient(flight.truth[k, 0, 0], flight.truth[k, 0, 1])
            H = np.array([[float(gx), float(gy), 0.0, 0.0, 0.0]])
            S = H @ P @ H.T + sensors.sigma_mag_nt[0]**2
            P = P - P @ H.T @ H @ P / S
        expected.append(np.sqrt(P[0, 0] + P[1, 1]))
    np.testing.assert_allclose(bound.position_sigma_m[:, 0], expected, rtol=1e-6)


def test_odometry_step_is_the_numerical_jacobian():
    pose = np.array([100.0, -20.0, 0.7])
    F, Q = np.empty((5, 5)), np.empty((5, 5))
    uav_transition(pose[2], 48.0, 0.01, 0.1, 0.09, 1e-8, F, Q)
    F_num, G_num = numerical_transition(pose, 48.0, 0.01, 0.1)
    np.testing.assert_allclose(F, F_num, atol=1e-6)
    np.testing.assert_allclose(Q, G_num @ np.diag([0.09, 1e-8]) @ G_num.T, atol=1e-9)


def test_rougher_map_lowers_and_noisier_magnetometer_raises_the_bound(one_uav_flight, nav_map):
    """The readings' information is g g' / sigma^2: doubling the map's anomaly quadruples it,
    tripling sigma divides it by nine; the bound moves the same way at every step."""
    config, flight = one_uav_flight
    sensors = Noise.from_config(config)
    base = group_bound(flight, sensors, nav_map).position_sigma_m[:, 0]
    rough = group_bound(flight, sensors,
                        nav_map.replace(anomaly_nt=2.0 * nav_map.anomaly_nt)).position_sigma_m
    noisy = group_bound(flight, dataclasses.replace(sensors,
                                                    sigma_mag_nt=3.0 * sensors.sigma_mag_nt),
                        nav_map).position_sigma_m
    assert np.all(rough[:, 0] <= base * (1 + 1e-12))
    assert np.all(noisy[:, 0] >= base * (1 - 1e-12))
    assert rough[-1, 0] < 0.95 * base[-1] and noisy[-1, 0] > 1.02 * base[-1]


def random_flight(rng: np.random.Generator, n: int, steps: int) -> Flight:
    """``n`` UAVs on gently turning tracks, each radio step a random matching with some
    ranges and readings lost."""
    dt, radio_every = 0.1, 2
    speed = rng.uniform(40.0, 60.0, (steps, n))
    yaw_rate = rng.normal(0.0, 0.01, (steps, n))
    truth = np.zeros((steps + 1, n, 3))
    truth[0, :, 0] = 2000.0 + rng.uniform(0, 500, n)
    truth[0, :, 1] = rng.uniform(-3000, 3000, n)
    for k in range(steps):
        x, y, h = motion.step_arrays(*truth[k].T, speed[k], yaw_rate[k], dt)
        truth[k + 1] = np.column_stack([x, y, h])
    radio = np.arange(radio_every, steps + 1, radio_every)
    partner = np.full((radio.size, n), -1)
    for r in range(radio.size):
        order = rng.permutation(n)
        for i, j in zip(order[0::2], order[1::2], strict=False):
            partner[r, i], partner[r, j] = j, i
    taken = rng.random((radio.size, n)) < 0.8
    ranged = (partner >= 0) & taken & taken[np.arange(radio.size)[:, None],
                                            np.maximum(partner, 0)]
    return Flight(dt_s=dt, truth=truth, speed_mps=speed, yaw_rate_rps=yaw_rate,
                  radio_step_k=radio, partner=partner, ranged=ranged,
                  read=rng.random((radio.size, n)) < 0.9)


def without_last_uav(flight: Flight) -> Flight:
    """The same flight with its last UAV gone, and the ranges to it."""
    last = flight.n_uavs - 1
    partner = flight.partner[:, :last].copy()
    ranged = flight.ranged[:, :last] & (partner != last)
    partner[partner == last] = -1
    return Flight(dt_s=flight.dt_s, truth=flight.truth[:, :last],
                  speed_mps=flight.speed_mps[:, :last], yaw_rate_rps=flight.yaw_rate_rps[:, :last],
                  radio_step_k=flight.radio_step_k, partner=partner, ranged=ranged,
                  read=flight.read[:, :last])


@pytest.mark.parametrize("seed", range(6))
def test_adding_a_uav_never_raises_any_bound(seed, nav_map):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    bigger = random_flight(rng, n + 1, 300)
    smaller = without_last_uav(bigger)
    with_it = group_bound(bigger, noise(n + 1), nav_map).position_sigma_m
    without = group_bound(smaller, noise(n), nav_map).position_sigma_m
    assert np.all(with_it[:, :n] <= without * (1 + 1e-9) + 1e-12)
    # The new UAV ranges to the group: somebody gains.
    assert (with_it[-1, :n] < without[-1] * (1 - 1e-6)).any()


def test_between_radio_steps_the_blocks_agree_with_the_whole_matrix():
    """The bound between updates comes from each UAV's own block carried step by step; at the
    next radio step the whole matrix, carried at once, must give the same blocks."""
    rng = np.random.default_rng(9)
    flight = random_flight(rng, 3, 41)
    every_step = dataclasses.replace(
        flight, radio_step_k=np.arange(1, 42), partner=np.full((41, 3), -1),
        ranged=np.zeros((41, 3), dtype=bool), read=np.zeros((41, 3), dtype=bool))
    every_step.read[1::2] = flight.read[:20]
    every_step.partner[1::2], every_step.ranged[1::2] = flight.partner[:20], flight.ranged[:20]
    a = group_bound(flight, noise(3), planar_map(0.01, 0.02))
    b = group_bound(every_step, noise(3), planar_map(0.01, 0.02))
    np.testing.assert_allclose(a.position_sigma_m, b.position_sigma_m, rtol=1e-9)
    assert a.covariance.shape == (UAV_STATES * 3,) * 2


def test_dead_reckoning_error_is_the_bound_without_measurements(nav_map):
    """With no ranges and no readings, dead reckoning is the efficient estimator: over 60
    trials its mean squared error at the end is the bound's square within Monte Carlo
    error (a wrong bias prior or odometry noise is a factor of 2)."""
    config = resolve_config(overrides=["scenario.n_uavs=1", "scenario.duration_s=120",
                                       "estimator=dead-reckoning", "output.bound=false"])
    squares, bounds = [], []
    for seed in range(60):
        record = run_trial(config, seed, nav_map)
        squares.append(position_errors_m(record.dead_reckoning, record.truth)[-1, 0]**2)
        flight = Flight.from_record(record)
        blind = dataclasses.replace(flight, read=np.zeros_like(flight.read))
        bounds.append(group_bound(blind, Noise.from_config(config),
                                  nav_map).position_sigma_m[-1, 0]**2)
    ratio = np.mean(squares) / np.mean(bounds)
    # |e|^2 of a 2-D Gaussian over 60 trials: relative standard error about 1/sqrt(60).
    assert 0.65 < ratio < 1.45, ratio


def test_filters_mean_squared_error_is_not_below_the_bound(nav_map):
    """Over 20 cooperative trials the filter's mean squared error, averaged over the flight,
    is not below the bound's square by more than the Monte Carlo error; and the summary's
    bound and efficiency are the record's."""
    config = resolve_config(overrides=[
        "scenario.n_uavs=2", "scenario.duration_s=60", "filter.particles=300",
        "filter.mode=tracked", "output.plots=false", "output.timeseries=false"])
    squares, bounds = [], []
    for seed in range(20):
        record = run_trial(config, seed, nav_map)
        assert record.crlb_sigma_m is not None
        errors = position_errors_m(record.estimate, record.truth)[:, 0]
        squares.append(np.mean(errors**2))
        bounds.append(np.mean(record.crlb_sigma_m[:, 0]**2))
        summary = summarize(record)
        assert summary["crlb_drms_m"] == pytest.approx(record.crlb_sigma_m[:, 0].mean())
        assert summary["efficiency"] == pytest.approx(errors.mean() / summary["crlb_drms_m"])
    standard_error = np.std(squares, ddof=1) / np.sqrt(len(squares))
    assert np.mean(squares) + 2.5 * standard_error >= np.mean(bounds)


def test_noiseless_ranges_and_an_overflowing_prior_give_a_bound_not_an_error():
    rng = np.random.default_rng(3)
    flight = random_flight(rng, 3, 60)
    exact = group_bound(flight, noise(3, sigma_range=0.0), planar_map(0.01, 0.02))
    noisy = group_bound(flight, noise(3), planar_map(0.01, 0.02))
    assert np.isfinite(exact.position_sigma_m).all()
    assert np.all(exact.position_sigma_m <= noisy.position_sigma_m * (1 + 1e-9))
    huge = dataclasses.replace(noise(3), start_sigma_m=1e308)
    overflow = group_bound(flight, huge, planar_map(0.01, 0.02)).position_sigma_m
    assert not np.isfinite(overflow[-1]).any()
