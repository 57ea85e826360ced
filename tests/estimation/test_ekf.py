"""The CRL ranging EKF: Jacobians, covariance algebra, and simulated flights (consistency)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
from differences import central_difference
from numpy.typing import NDArray
from scipy.stats import chi2

from coopnav.comms import paper_matchings
from coopnav.config import SensorsConfig, TrajectoryConfig
from coopnav.estimation import motion
from coopnav.estimation.dead_reckoning import motion_model
from coopnav.estimation.ekf import (
    INITIAL_SIGMA_HEADING_RAD,
    INITIAL_SIGMA_XY_M,
    RangingEKF,
    authors_state_noise,
    range_jacobian,
)

#: The paper's baseline (Table 1, section IV), as the default config holds it.
SENSORS = SensorsConfig()
LANES = TrajectoryConfig()
DT_S = 1 / SENSORS.range_rate_hz
SIGMA_V_MPS = SENSORS.sigma_v_mps
SIGMA_W_RPS = float(np.deg2rad(SENSORS.sigma_yaw_rate_dps))
SIGMA_RANGE_M = SENSORS.sigma_range_m
#: Amplitude and frequency of the truth's small yaw-rate sine: headings swing by +-0.02 rad,
#: the lanes stay about parallel (paper section IV flies straight lanes).
YAW_AMPLITUDE_RPS = 2e-4
YAW_FREQUENCY_RADPS = 0.01


def random_covariance(m: int, rng: np.random.Generator) -> NDArray[np.float64]:
    a = rng.standard_normal((m, m))
    return a @ a.T / m + np.eye(m)


def lane_poses(n: int) -> NDArray[np.float64]:
    """UAVs side by side on parallel eastbound lanes."""
    return np.column_stack([np.zeros(n), LANES.lane_spacing_m * np.arange(n), np.zeros(n)])


@dataclass(frozen=True)
class Flight:
    """One simulated flight with the filter's inputs; step k moves truth[k] to truth[k + 1]."""

    truth: NDArray[np.float64]  # (K + 1, N, 3)
    initial: NDArray[np.float64]  # (N, 3) initial estimate
    speed_mps: NDArray[np.float64]  # (K, N) measured
    yaw_rate_rps: NDArray[np.float64]  # (K, N) measured
    pairs: tuple[NDArray[np.int64], ...]  # per step, ranged after the move
    ranges_m: tuple[NDArray[np.float64], ...]


def simulate_flight(n: int, steps: int, rng: np.random.Generator,
                    bias_fraction: float) -> Flight:
    """Lanes, the paper's varying speeds 50 + 10 sin(0.05 t + phi), noisy odometry and ranges."""
    phase = rng.uniform(0, 2 * np.pi, (2, n))
    t = DT_S * np.arange(1, steps + 1)[:, None]
    speed = LANES.speed_mean_mps + LANES.speed_amplitude_mps * np.sin(
        LANES.speed_frequency_radps * t + phase[0])
    yaw_rate = YAW_AMPLITUDE_RPS * np.sin(YAW_FREQUENCY_RADPS * t + phase[1])
    truth = np.empty((steps + 1, n, 3))
    truth[0] = lane_poses(n)
    for k in range(steps):
        truth[k + 1] = motion_model(truth[k], speed[k], yaw_rate[k], DT_S)
    bias = rng.standard_normal((2, n)) * bias_fraction * [[SIGMA_V_MPS], [SIGMA_W_RPS]]
    measured_speed = speed + bias[0] + SIGMA_V_MPS * rng.standard_normal(speed.shape)
    measured_yaw = yaw_rate + bias[1] + SIGMA_W_RPS * rng.standard_normal(speed.shape)
    initial = truth[0] + rng.standard_normal((n, 3)) * [
        INITIAL_SIGMA_XY_M, INITIAL_SIGMA_XY_M, INITIAL_SIGMA_HEADING_RAD]
    matchings = [np.array(m) for m in paper_matchings(n)]
    pairs = tuple(matchings[(k + 1) % 3] for k in range(steps))
    ranges = tuple(true_distances(truth[k + 1], p) + SIGMA_RANGE_M * rng.standard_normal(len(p))
                   for k, p in enumerate(pairs))
    return Flight(truth, initial, measured_speed, measured_yaw, pairs, ranges)


def true_distances(poses: NDArray[np.float64], pairs: NDArray[np.int64]) -> NDArray[np.float64]:
    delta = poses[..., pairs[:, 0], :2] - poses[..., pairs[:, 1], :2]
    return np.asarray(np.hypot(delta[..., 0], delta[..., 1]))


@dataclass(frozen=True)
class Run:
    flight: Flight
    ekf_poses: NDArray[np.float64]  # (K + 1, N, 3)
    dr_poses: NDArray[np.float64]  # (K + 1, N, 3)
    filters: dict[int, RangingEKF]  # snapshots after the steps asked for
    final: RangingEKF


def run_filters(flight: Flight, snapshot_every: int = 0) -> Run:
    """The EKF and dead reckoning over a flight; filter copies every ``snapshot_every`` steps."""
    ekf = RangingEKF(flight.initial, SIGMA_V_MPS, SIGMA_W_RPS)
    ekf_poses = [ekf.poses.copy()]
    dr_poses = [flight.initial]
    filters = {}
    for k in range(len(flight.pairs)):
        ekf.predict(flight.speed_mps[k], flight.yaw_rate_rps[k], DT_S)
        ekf.update_ranges(flight.pairs[k], flight.ranges_m[k], SIGMA_RANGE_M)
        ekf_poses.append(ekf.poses.copy())
        dr_poses.append(motion_model(dr_poses[-1], flight.speed_mps[k], flight.yaw_rate_rps[k],
                                     DT_S))
        if snapshot_every and (k + 1) % snapshot_every == 0:
            filters[k + 1] = ekf.copy()
    return Run(flight, np.array(ekf_poses), np.array(dr_poses), filters, ekf)


def relative_error_rms_m(estimate: NDArray[np.float64], truth: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
    """RMS over all pairs of the error of p_i - p_j, per time, m."""
    rel = estimate[:, :, None, :2] - estimate[:, None, :, :2]
    rel_true = truth[:, :, None, :2] - truth[:, None, :, :2]
    n = truth.shape[1]
    return np.asarray(np.sqrt(np.sum((rel - rel_true) ** 2, axis=(1, 2, 3)) / (n * (n - 1))))


def shape_error_rms_m(estimate: NDArray[np.float64], truth: NDArray[np.float64]
                      ) -> NDArray[np.float64]:
    """RMS position error per time after the best rotation and translation (Procrustes).

    What ranges can fix: the group's shape, not where it is nor how it is turned.
    """
    errors = []
    for e, t in zip(estimate[:, :, :2], truth[:, :, :2], strict=True):
        e0, t0 = e - e.mean(axis=0), t - t.mean(axis=0)
        u, _, vt = np.linalg.svd(e0.T @ t0)
        d = np.sign(np.linalg.det(u @ vt))
        rotation = u @ np.diag([1.0, d]) @ vt
        errors.append(np.sqrt(np.mean(np.sum((e0 @ rotation - t0) ** 2, axis=1))))
    return np.array(errors)


# --- Jacobians and covariance algebra --------------------------------------------------------


def test_range_jacobian_matches_central_differences():
    rng = np.random.default_rng(2)
    n = 6
    x = np.column_stack([rng.uniform(-5e3, 5e3, (n, 2)), rng.uniform(-np.pi, np.pi, n)]).ravel()
    pairs = np.array([[0, 1], [2, 5], [4, 3], [1, 2]])

    def h(state):
        return true_distances(state.reshape(-1, 3), pairs)

    np.testing.assert_allclose(range_jacobian(x, pairs), central_difference(h, x, 1e-3),
                               atol=1e-9)


def dense(blocks: NDArray[np.float64]) -> NDArray[np.float64]:
    """The block-diagonal matrix of ``(N, a, b)`` blocks."""
    n, a, b = blocks.shape
    out = np.zeros((n * a, n * b))
    for i in range(n):
        out[i * a:(i + 1) * a, i * b:(i + 1) * b] = blocks[i]
    return out


def test_predict_is_the_textbook_dense_prediction():
    rng = np.random.default_rng(3)
    n = 7
    sigma_v, sigma_w = rng.uniform(0.1, 1, n), rng.uniform(1e-5, 1e-3, n)
    ekf = RangingEKF(lane_poses(n), sigma_v, sigma_w)
    ekf.P = random_covariance(3 * n, rng)
    P0, x0 = ekf.P.copy(), ekf.poses.copy()
    speed, yaw_rate = rng.uniform(40, 60, n), rng.uniform(-0.1, 0.1, n)
    ekf.predict(speed, yaw_rate, DT_S)
    F_blocks, G_blocks = motion.jacobians(x0[:, 2], speed, yaw_rate, DT_S)
    F, G = dense(F_blocks), dense(G_blocks)
    u_variance = np.diag(np.column_stack([sigma_v, sigma_w]).ravel() ** 2)
    np.testing.assert_allclose(ekf.P, F @ P0 @ F.T + G @ u_variance @ G.T, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ekf.poses, motion_model(x0, speed, yaw_rate, DT_S))
    assert np.array_equal(ekf.P, ekf.P.T)


def test_update_is_the_textbook_joseph_update():
    rng = np.random.default_rng(4)
    n = 8
    ekf = RangingEKF(lane_poses(n) + rng.normal(0, 200, (n, 3)) * [1, 1, 0], 0.3, 1e-4)
    ekf.P = random_covariance(3 * n, rng)
    x0, P0 = ekf.x.copy(), ekf.P.copy()
    pairs = np.array(paper_matchings(n)[2])
    z = true_distances(x0.reshape(-1, 3), pairs) + rng.normal(0, 2, len(pairs))
    sigma = rng.uniform(0.5, 2, len(pairs))
    ekf.update_ranges(pairs, z, sigma)
    H, R = range_jacobian(x0, pairs), np.diag(sigma**2)
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    A = np.eye(3 * n) - K @ H
    np.testing.assert_allclose(ekf.x, x0 + K @ (z - true_distances(x0.reshape(-1, 3), pairs)),
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ekf.P, A @ P0 @ A.T + K @ R @ K.T, rtol=1e-10, atol=1e-12)
    assert np.array_equal(ekf.P, ekf.P.T)
    innovation = z - true_distances(x0.reshape(-1, 3), pairs)
    S = H @ P0 @ H.T + R
    assert ekf.nis_sum == pytest.approx(innovation @ np.linalg.solve(S, innovation), rel=1e-10)
    assert ekf.nis_ranges == len(pairs)


def test_headings_stay_wrapped():
    ekf = RangingEKF([[0, 0, 3.1], [0, 1000, -3.1 - 2 * np.pi]], 0.3, 1e-4)
    assert ekf.poses[1, 2] == pytest.approx(-3.1)
    for _ in range(10):
        ekf.predict([50, 50], [0.5, -0.5], DT_S)
    np.testing.assert_allclose(ekf.poses[:, 2], [3.1 + 1 - 2 * np.pi, -3.1 - 1 + 2 * np.pi])
    # After turning, heading and position errors are correlated, so a range turns UAV 0 too:
    # a longer one turns it past +pi, where the update must wrap it.
    ekf.x[2] = np.pi - 1e-9
    ekf.update_ranges([[0, 1]], [true_distances(ekf.poses, np.array([[0, 1]]))[0] + 20], 1.0)
    assert -np.pi <= ekf.poses[0, 2] < -np.pi + 0.01


def test_coincident_pair_is_skipped_and_counted():
    ekf = RangingEKF([[0, 0, 0], [0, 0, 0], [0, 1000, 0]], 0.3, 1e-4)
    x0, P0 = ekf.x.copy(), ekf.P.copy()
    ekf.update_ranges(np.empty((0, 2)), [], 1.0)
    ekf.update_ranges([[0, 1]], [5.0], 1.0)
    assert ekf.skipped_pairs == 1
    assert np.array_equal(ekf.x, x0) and np.array_equal(ekf.P, P0)
    ekf.update_ranges([[0, 1], [1, 2]], [5.0, 1001.0], 1.0)
    assert ekf.skipped_pairs == 2
    assert ekf.x[7] > x0[7]  # the defined pair was used: UAV 2 pushed away from UAV 1


def test_gate_rejects_outliers_only_when_enabled():
    poses = lane_poses(4)
    pairs = np.array([[0, 1], [2, 3]])
    ranges = np.array([1000.0 + 50.0, 1000.2])  # the first is a 50-sigma outlier
    gated = RangingEKF(poses, 0.3, 1e-4, gate_probability=0.999)
    gated.update_ranges(pairs, ranges, 1.0)
    assert gated.rejected_ranges == 1
    # The innovation of the range used alone: 0.2 m against its predicted variance.
    assert gated.nis_ranges == 1
    H = range_jacobian(poses.ravel(), np.array([[2, 3]]))
    variance = (H @ RangingEKF(poses, 0.3, 1e-4).P @ H.T)[0, 0] + 1.0
    assert gated.nis_sum == pytest.approx(0.2**2 / variance, rel=1e-9)
    assert gated.x[4] == pytest.approx(poses[1, 1])  # UAV 1 untouched by the outlier
    assert gated.x[10] > poses[3, 1]  # the good range was used
    plain = RangingEKF(poses, 0.3, 1e-4)
    plain.update_ranges(pairs, ranges, 1.0)
    assert plain.rejected_ranges == 0
    assert plain.nis_ranges == 2 and plain.nis_sum > 100
    assert plain.x[4] > poses[1, 1] + 10


def test_relative_positions_and_covariance():
    rng = np.random.default_rng(5)
    n = 5
    ekf = RangingEKF(lane_poses(n) + rng.normal(0, 10, (n, 3)), 0.3, 1e-4)
    ekf.P = random_covariance(3 * n, rng)
    np.testing.assert_allclose(ekf.relative_positions(2), ekf.poses[:, :2] - ekf.poses[2, :2])
    A = np.zeros((2, 3 * n))
    A[:, 3:5], A[:, 12:14] = np.eye(2), -np.eye(2)  # p_1 - p_4
    np.testing.assert_allclose(ekf.relative_covariance(1, 4), A @ ekf.P @ A.T, rtol=1e-12)
    assert np.array_equal(ekf.relative_covariance(3, 3), np.zeros((2, 2)))


def test_copy_is_independent():
    ekf = RangingEKF(lane_poses(3), 0.3, 1e-4, gate_probability=0.99)
    twin = ekf.copy()
    twin.predict(np.full(3, 50.0), np.zeros(3), DT_S)
    twin.update_ranges([[0, 0]], [1.0], 1.0)
    assert np.array_equal(ekf.poses, lane_poses(3))
    assert ekf.skipped_pairs == 0 and twin.skipped_pairs == 1
    assert not np.array_equal(ekf.P, twin.P)
    assert twin.gate_probability == 0.99


def test_same_state_holds_exactly_when_the_same_inputs_give_the_same_numbers():
    ekf = RangingEKF(lane_poses(3), 0.3, 1e-4)
    twin = ekf.copy()
    assert ekf.same_state(twin) and twin.same_state(ekf)
    for filter_ in (ekf, twin):
        filter_.predict(np.full(3, 50.0), np.zeros(3), DT_S)
    assert ekf.same_state(twin)  # the same step on the same state
    twin.update_ranges([[0, 1]], [500.0], 1.0)
    assert not ekf.same_state(twin)
    ekf.update_ranges([[0, 1]], [500.0], 1.0)
    assert ekf.same_state(twin)
    counted = twin.copy()
    counted.rejected_ranges += 1
    assert not twin.same_state(counted)
    dropped = twin.copy()
    dropped.drop(2)
    assert not twin.same_state(dropped) and not dropped.same_state(twin)
    gated = RangingEKF(lane_poses(3), 0.3, 1e-4, gate_probability=0.99)
    assert not RangingEKF(lane_poses(3), 0.3, 1e-4).same_state(gated)
    # Bit for bit: -0.0 and 0.0 are equal numbers, not the same state.
    signed = RangingEKF(lane_poses(3), 0.3, 1e-4)
    signed.x[2] = -0.0
    assert not RangingEKF(lane_poses(3), 0.3, 1e-4).same_state(signed)


def test_ranges_carry_no_absolute_information():
    """Translating or rotating the initial estimate translates or rotates every later one."""
    flight = simulate_flight(4, 300, np.random.default_rng(6), bias_fraction=0.1)
    base = run_filters(flight).ekf_poses
    shift = np.array([120.0, -75.0, 0.0])
    shifted = run_filters(replace(flight, initial=flight.initial + shift))
    np.testing.assert_allclose(shifted.ekf_poses - shift, base, atol=1e-6)
    gamma = 0.3
    c, s = np.cos(gamma), np.sin(gamma)
    turned_initial = np.column_stack([c * flight.initial[:, 0] - s * flight.initial[:, 1],
                                      s * flight.initial[:, 0] + c * flight.initial[:, 1],
                                      flight.initial[:, 2] + gamma])
    turned = run_filters(replace(flight, initial=turned_initial)).ekf_poses
    np.testing.assert_allclose(c * base[..., 0] - s * base[..., 1], turned[..., 0], atol=1e-6)
    np.testing.assert_allclose(s * base[..., 0] + c * base[..., 1], turned[..., 1], atol=1e-6)


# --- Simulated flights with the paper's noise ------------------------------------------------

#: Five minutes at 5 Hz, a few flights per group size.
FLIGHT_STEPS = 1500
FLIGHTS = 3


@pytest.fixture(scope="module", params=[4, 8], ids=lambda n: f"N={n}")
def paper_runs(request) -> list[Run]:
    rng = np.random.default_rng(100 + request.param)
    return [run_filters(simulate_flight(request.param, FLIGHT_STEPS, rng,
                                        SENSORS.bias_fraction)) for _ in range(FLIGHTS)]


def test_covariance_stays_symmetric_positive_definite(paper_runs):
    for run in paper_runs:
        P = run.final.P
        assert np.array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0
        assert run.final.skipped_pairs == 0


def test_covariance_stays_positive_definite_over_an_hour():
    """The paper's flight length, 18,000 radio steps: no loss of symmetry or definiteness."""
    run = run_filters(simulate_flight(4, 18_000, np.random.default_rng(8),
                                      SENSORS.bias_fraction), snapshot_every=6_000)
    for ekf in run.filters.values():
        assert np.array_equal(ekf.P, ekf.P.T)
        assert np.linalg.eigvalsh(ekf.P).min() > 0
    assert shape_error_rms_m(run.ekf_poses[-1:], run.flight.truth[-1:])[0] < 3.0


@pytest.mark.parametrize(("n", "sigma_range_m"), [(4, SIGMA_RANGE_M), (4, 1e-6), (8, 1e-3),
                                                  (8, 1e-6)])
def test_covariance_stays_positive_definite_through_precise_ranges(n, sigma_range_m):
    """Thousands of range updates, down to ranges a million times more precise than the
    paper's, whose P has eigenvalues from ~1e-12 (the shape) to ~1e2 (the group's unobserved
    translation and turn): after every update P is symmetric and positive definite."""
    steps = 2_500
    rng = np.random.default_rng(9 + n)
    flight = simulate_flight(n, steps, rng, SENSORS.bias_fraction)
    ekf = RangingEKF(flight.initial, SIGMA_V_MPS, SIGMA_W_RPS)
    for k in range(steps):
        pairs = flight.pairs[k]
        ranges = (true_distances(flight.truth[k + 1], pairs)
                  + sigma_range_m * rng.standard_normal(len(pairs)))
        ekf.predict(flight.speed_mps[k], flight.yaw_rate_rps[k], DT_S)
        ekf.update_ranges(pairs, ranges, sigma_range_m)
        assert np.array_equal(ekf.P, ekf.P.T), k
        np.linalg.cholesky(ekf.P)
        assert np.linalg.eigvalsh(ekf.P).min() > 0, k
    assert sum(len(pairs) for pairs in flight.pairs) >= 5_000


def test_distance_error_of_measured_pairs_is_the_papers_order(paper_runs):
    """Paper Table 3: about 0.6 m. This filter sees no lag and an exact motion model, so it
    does better (about 0.25 m); the band catches a filter that ignores or overfits ranges."""
    errors = []
    for run in paper_runs:
        pairs = np.vstack(paper_matchings(run.flight.truth.shape[1]))
        errors.append(np.mean(np.abs(true_distances(run.ekf_poses[1:], pairs)
                                     - true_distances(run.flight.truth[1:], pairs))))
    assert 0.1 < np.mean(errors) < 1.0, errors


def test_shape_stays_bounded_while_dead_reckoning_drifts(paper_runs):
    last_minute = int(60 / DT_S)
    for run in paper_runs:
        truth = run.flight.truth
        ekf_shape = shape_error_rms_m(run.ekf_poses[::10], truth[::10])
        dr_shape = shape_error_rms_m(run.dr_poses[-1:], truth[-1:])[0]
        assert ekf_shape.max() < 3.0, ekf_shape.max()
        assert ekf_shape[-last_minute // 10:].mean() < 2.0
        assert dr_shape > 5 * ekf_shape[-1]
        # Raw p_i - p_j also carries the group's turn, which ranges cannot see (left to CML).
        ekf_relative = relative_error_rms_m(run.ekf_poses, truth)
        dr_relative = relative_error_rms_m(run.dr_poses, truth)
        assert ekf_relative.max() < 10.0, ekf_relative.max()
        assert dr_relative[-1] > 4 * ekf_relative[-1]


def test_group_drifts_along_track_as_dead_reckoning(paper_runs):
    """Ranges see no translation: the along-track centroid error follows dead reckoning's,
    and it is far larger than the distance error. (Cross-track the filter does better: the
    1 m start positions over a 1 km-spaced group pin its rotation, and so the mean heading.)"""
    ekf_x = np.array([r.ekf_poses[-1, :, 0].mean() - r.flight.truth[-1, :, 0].mean()
                      for r in paper_runs])
    dr_x = np.array([r.dr_poses[-1, :, 0].mean() - r.flight.truth[-1, :, 0].mean()
                     for r in paper_runs])
    assert np.mean(np.abs(ekf_x - dr_x)) < 0.25 * np.sqrt(np.mean(dr_x**2)), (ekf_x, dr_x)


# --- Consistency -----------------------------------------------------------------------------

NEES_RUNS = 30
NEES_STEPS = 300
NEES_EVERY = 10


def test_relative_position_nees_is_consistent():
    """With no biases the filter's model is exact: the averaged NEES of p_j - p_0 (2 dof)
    lies in the two-sided 95% band of chi2(2 R) / R (Bar-Shalom et al., 2001, sec. 5.4)."""
    n = 6
    rng = np.random.default_rng(7)
    steps = range(NEES_EVERY, NEES_STEPS + 1, NEES_EVERY)
    nees = np.zeros((NEES_RUNS, len(steps), n - 1))
    nis_sum, nis_ranges = 0.0, 0
    for r in range(NEES_RUNS):
        run = run_filters(simulate_flight(n, NEES_STEPS, rng, bias_fraction=0.0), NEES_EVERY)
        nis_sum += run.final.nis_sum
        nis_ranges += run.final.nis_ranges
        for c, k in enumerate(steps):
            ekf, truth = run.filters[k], run.flight.truth[k]
            for j in range(1, n):
                e = (ekf.poses[j, :2] - ekf.poses[0, :2]) - (truth[j, :2] - truth[0, :2])
                nees[r, c, j - 1] = e @ np.linalg.solve(ekf.relative_covariance(j, 0), e)
    average = nees.mean(axis=0)
    low = chi2.ppf(0.025, 2 * NEES_RUNS) / NEES_RUNS
    high = chi2.ppf(0.975, 2 * NEES_RUNS) / NEES_RUNS
    inside = np.mean((average >= low) & (average <= high))
    assert inside >= 0.9, (inside, average.mean())
    assert 1.6 < average.mean() < 2.4
    # The normalized innovations squared of every range: chi2 of as many dof as ranges.
    assert nis_ranges == NEES_RUNS * NEES_STEPS * (n // 2)
    assert chi2.ppf(0.005, nis_ranges) < nis_sum < chi2.ppf(0.995, nis_ranges), \
        nis_sum / nis_ranges


def test_dropping_a_uav_marginalizes_it_out_exactly():
    """Dropping UAV 2 and filtering without it gives the others' estimate and covariance of
    the full filter in which UAV 2 is never ranged: an unobserved state does not move them."""
    rng = np.random.default_rng(8)
    n, lost = 5, 2
    full = RangingEKF(lane_poses(n) + rng.normal(0, 5, (n, 3)), 0.3, 1e-3)
    full.P = random_covariance(3 * n, rng)
    shrunk = full.copy()
    shrunk.drop(lost)
    assert shrunk.members.tolist() == [0, 1, 3, 4] and shrunk.n_uavs == 4
    others = np.flatnonzero(np.repeat(np.arange(n) != lost, 3))
    pairs = np.array([[0, 1], [3, 4], [1, 3], [0, 4]])
    for _ in range(20):
        speed, yaw_rate = rng.uniform(40, 60, n), rng.normal(0, 0.01, n)
        z = true_distances(full.poses, pairs) + rng.normal(0, 1, len(pairs))
        for ekf in (full, shrunk):
            ekf.predict(speed, yaw_rate, DT_S)
            ekf.update_ranges(pairs, z, 1.0)
    np.testing.assert_allclose(shrunk.x, full.x[others], rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(shrunk.P, full.P[np.ix_(others, others)], rtol=1e-8, atol=1e-10)
    assert np.isnan(shrunk.poses[lost]).all()
    np.testing.assert_allclose(np.delete(shrunk.poses, lost, axis=0),
                               np.delete(full.poses, lost, axis=0), rtol=1e-10)
    relative = shrunk.relative_positions(3)
    assert np.isnan(relative[lost]).all() and np.array_equal(relative[3], [0.0, 0.0])
    np.testing.assert_allclose(shrunk.relative_covariance(1, 4), full.relative_covariance(1, 4),
                               rtol=1e-8)


def test_ranges_to_a_dropped_uav_are_skipped_and_counted():
    ekf = RangingEKF(lane_poses(4), 0.3, 1e-4)
    ekf.drop(1)
    x0, P0 = ekf.x.copy(), ekf.P.copy()
    ekf.update_ranges([[0, 1], [1, 2]], [900.0, 900.0], 1.0)
    assert ekf.skipped_pairs == 2
    assert np.array_equal(ekf.x, x0) and np.array_equal(ekf.P, P0)
    ekf.update_ranges([[0, 1], [2, 3]], [900.0, 1010.0], 1.0)
    assert ekf.skipped_pairs == 3 and not np.array_equal(ekf.x, x0)
    with pytest.raises(ValueError, match="UAV 1 is not in the filter"):
        ekf.drop(1)
    with pytest.raises(ValueError, match="UAV 1 is not in the filter"):
        ekf.relative_positions(1)


@pytest.mark.parametrize("dropped", [(), (1,), (0, 3)])
@pytest.mark.parametrize("authors_noise", [False, True])
def test_predict_and_update_is_predict_then_update_bit_for_bit(dropped, authors_noise):
    """The cooperative estimator's one-call step gives the numbers and counts of the two
    calls, with members dropped (pairs to them left out), the authors' state noise, and the
    gate rejecting outliers."""
    rng = np.random.default_rng(11)
    n = 5
    poses = lane_poses(n) + rng.normal(0, 5, (n, 3))
    one = RangingEKF(poses, 0.3, 1e-3, gate_probability=0.999)
    one.P = random_covariance(3 * n, rng)
    for uav in dropped:
        one.drop(uav)
    two = one.copy()
    state_noise = authors_state_noise(np.full(n, 0.3), np.full(n, 1e-3), DT_S) if (
        authors_noise) else None
    pairs = np.array([[0, 1], [2, 3], [2, 4], [1, 4]])
    for step in range(30):
        speed, yaw_rate = rng.uniform(40, 60, n), rng.normal(0, 0.01, n)
        z = true_distances(lane_poses(n), pairs) + rng.normal(0, 1, len(pairs))
        z[step % 4] += 50.0 * (step % 3 == 0)
        sigma = rng.uniform(0.5, 1.5, len(pairs))
        used = pairs[: step % 5]
        one.predict_and_update(speed, yaw_rate, DT_S, state_noise, used, z[: used.shape[0]],
                               sigma[: used.shape[0]])
        two.predict(speed, yaw_rate, DT_S, state_noise)
        two.update_ranges(used, z[: used.shape[0]], sigma[: used.shape[0]])
        assert np.array_equal(one.x, two.x) and np.array_equal(one.P, two.P), step
    assert (one.skipped_pairs, one.rejected_ranges) == (two.skipped_pairs, two.rejected_ranges)
    assert one.rejected_ranges > 0 and (one.skipped_pairs > 0) == bool(dropped)


def test_predict_and_update_refuses_mismatched_ranges():
    ekf = RangingEKF(lane_poses(3), 0.3, 1e-3)
    with pytest.raises(ValueError, match="2 pairs but 1 ranges"):
        ekf.predict_and_update(np.ones(3), np.zeros(3), DT_S, None, np.array([[0, 1], [1, 2]]),
                               np.ones(1), np.ones(1))
    with pytest.raises(ValueError):
        ekf.predict_and_update(np.ones(2), np.zeros(3), DT_S, None, np.zeros((0, 2)),
                               np.ones(0), np.ones(0))


def test_rotation_variance_is_that_of_the_best_fit_rotation():
    """The EKF's rotation variance against the spread of the Procrustes angle (the metric's
    own code) of shapes drawn from N(x, P), for a covariance with correlations."""
    from coopnav.metrics import best_fit_rotation

    rng = np.random.default_rng(8)
    poses = np.column_stack([rng.uniform(-800, 800, 5), rng.uniform(-600, 600, 5),
                             rng.uniform(-np.pi, np.pi, 5)])
    ekf = RangingEKF(poses, SIGMA_V_MPS, SIGMA_W_RPS)
    root = rng.normal(0.0, 1.5, (15, 15))
    ekf.P = root @ root.T
    draws = rng.multivariate_normal(ekf.x, ekf.P, 40_000).reshape(-1, 5, 3)[:, :, :2]
    angles, _ = best_fit_rotation(draws, np.broadcast_to(poses[:, :2], draws.shape))
    assert ekf.rotation_variance() == pytest.approx(np.var(angles), rel=0.03)


def test_rotation_variance_is_zero_for_an_exact_shape_and_grows_without_ranges_to_see_it():
    # A formation (one heading, one speed): the common rotation stays unobservable.
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 500.0, 0.0], [300.0, -400.0, 0.0]])
    exact = RangingEKF(poses, SIGMA_V_MPS, SIGMA_W_RPS, initial_sigma_xy_m=0.0,
                       initial_sigma_heading_rad=0.0)
    assert exact.rotation_variance() == 0.0
    assert RangingEKF(poses[:1], SIGMA_V_MPS, SIGMA_W_RPS).rotation_variance() == 0.0
    ekf = RangingEKF(poses, SIGMA_V_MPS, SIGMA_W_RPS)
    spread = np.sum((poses[:, :2] - poses[:, :2].mean(axis=0)) ** 2)
    # Isotropic 1 m position errors: var = sigma^2 / sum |q|^2.
    assert ekf.rotation_variance() == pytest.approx(INITIAL_SIGMA_XY_M**2 / spread)
    pairs = np.array([[0, 1], [1, 2], [0, 2]])
    variances = [ekf.rotation_variance()]
    for _ in range(300):
        ekf.predict(np.full(3, 50.0), np.zeros(3), DT_S)
        true = np.linalg.norm(ekf.x.reshape(-1, 3)[pairs[:, 0], :2]
                              - ekf.x.reshape(-1, 3)[pairs[:, 1], :2], axis=1)
        ekf.update_ranges(pairs, true, SIGMA_RANGE_M)
        variances.append(ekf.rotation_variance())
    assert variances[-1] > 2 * variances[0]
    assert np.all(np.diff(variances[::10]) > 0)
    # A partner flying another way makes the rotation of positions alone observable.
    ekf.x[8] += 0.3
    for _ in range(300):
        ekf.predict(np.full(3, 50.0), np.zeros(3), DT_S)
    ekf_before = ekf.rotation_variance()
    for _ in range(300):
        ekf.predict(np.full(3, 50.0), np.zeros(3), DT_S)
        true = np.linalg.norm(ekf.x.reshape(-1, 3)[pairs[:, 0], :2]
                              - ekf.x.reshape(-1, 3)[pairs[:, 1], :2], axis=1)
        ekf.update_ranges(pairs, true, SIGMA_RANGE_M)
    assert ekf.rotation_variance() < ekf_before
