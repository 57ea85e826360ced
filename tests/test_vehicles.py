"""The bicycle model against closed-form arcs, the line follower's convergence, the lanes."""

from __future__ import annotations

import math

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings
from scipy import stats

from coopnav.config import ControllerConfig, TrajectoryConfig
from coopnav.vehicles import (
    advance,
    make_lanes,
    max_along_track_m,
    per_uav,
    steering,
    wrap_angle,
    yaw_rate,
)
from coopnav.vehicles._bicycle import STRAIGHT_TURN_RAD


def circle(pose, v, w, t):
    """The closed-form pose after ``t`` at constant speed ``v`` and yaw rate ``w != 0``."""
    x0, y0, th0 = pose[:, 0], pose[:, 1], pose[:, 2]
    th = th0 + w * t
    return np.column_stack([x0 + v / w * (np.sin(th) - np.sin(th0)),
                            y0 - v / w * (np.cos(th) - np.cos(th0)), th])


def random_motion(rng, n, w_max=0.5):
    pose = np.column_stack([rng.uniform(-1e5, 1e5, n), rng.uniform(-1e5, 1e5, n),
                            rng.uniform(-np.pi, np.pi, n)])
    v = rng.uniform(1.0, 100.0, n)
    w = rng.uniform(0.01, w_max, n) * rng.choice([-1.0, 1.0], n)
    return pose, v, w


def test_one_step_is_the_closed_form_circle():
    pose, v, w = random_motion(np.random.default_rng(1), 500)
    for t in (0.1, 1.0, 7.3, 40.0):
        np.testing.assert_allclose(advance(pose, v, w, t), circle(pose, v, w, t),
                                   rtol=0, atol=1e-6)


def test_arcs_compose_exactly_many_small_steps_equal_one_big_step():
    pose, v, w = random_motion(np.random.default_rng(2), 50)
    t, steps = 60.0, 600
    stepped = pose.copy()
    for _ in range(steps):
        stepped = advance(stepped, v, w, t / steps)
    np.testing.assert_allclose(stepped, advance(pose, v, w, t), rtol=0, atol=1e-6)
    np.testing.assert_allclose(stepped, circle(pose, v, w, t), rtol=0, atol=1e-6)


def test_a_full_turn_comes_back_and_the_radius_is_v_over_w():
    pose, v, w = random_motion(np.random.default_rng(3), 20)
    period = 2 * np.pi / np.abs(w)
    back = advance(pose, v, w, period)
    np.testing.assert_allclose(back[:, :2], pose[:, :2], atol=1e-6)
    half = advance(pose, v, w, period / 2)
    np.testing.assert_allclose(np.hypot(*(half[:, :2] - pose[:, :2]).T), 2 * v / np.abs(w),
                               rtol=1e-9)


def test_zero_yaw_rate_is_a_straight_line():
    pose, v, _ = random_motion(np.random.default_rng(4), 100)
    t = 12.5
    out = advance(pose, v, np.zeros(100), t)
    np.testing.assert_allclose(out[:, 0], pose[:, 0] + v * t * np.cos(pose[:, 2]), atol=1e-8)
    np.testing.assert_allclose(out[:, 1], pose[:, 1] + v * t * np.sin(pose[:, 2]), atol=1e-8)
    np.testing.assert_array_equal(out[:, 2], pose[:, 2])


def test_tiny_yaw_rates_are_continuous_across_the_straight_threshold():
    pose = np.array([[10.0, -5.0, 0.7]] * 5)
    v, t = np.full(5, 60.0), 0.1
    turns = np.array([0.0, 0.5, 0.999, 1.001, 2.0]) * STRAIGHT_TURN_RAD
    out = advance(pose, v, turns / t, t)
    # Lipschitz in the yaw rate: |dp/dw| <= v t^2 / 2 for one step.
    for a in range(5):
        for b in range(5):
            gap = np.hypot(*(out[a, :2] - out[b, :2]))
            assert gap <= v[0] * t**2 / 2 * abs(turns[a] - turns[b]) / t + 1e-12
    # Above the threshold the exact formula and the series agree with the circle to first order.
    w = 1e-6
    expected = circle(pose[:1], v[:1], np.array([w]), 100.0)
    np.testing.assert_allclose(advance(pose[:1], v[:1], np.array([w]), 100.0), expected,
                               atol=1e-5)


@given(v=st.floats(0.0, 200.0), steer=st.floats(-1.4, 1.4), wheelbase=st.floats(0.5, 50.0))
def test_yaw_rate_is_v_tan_steer_over_wheelbase(v, steer, wheelbase):
    got = yaw_rate(np.array([v]), np.array([steer]), wheelbase)[0]
    assert got == pytest.approx(v * math.tan(steer) / wheelbase, rel=1e-12, abs=1e-300)


def test_a_steady_turn_runs_on_the_bicycle_radius():
    wheelbase, steer, v = 15.0, np.deg2rad(10.0), 50.0
    radius = wheelbase / math.tan(steer)
    pose = np.zeros((1, 3))
    w = yaw_rate(np.array([v]), np.array([steer]), wheelbase)
    half_turn = math.pi * radius / v
    for _ in range(100):
        pose = advance(pose, np.array([v]), w, half_turn / 100)
    assert pose[0, 1] == pytest.approx(2 * radius, rel=1e-9)
    assert pose[0, 0] == pytest.approx(0.0, abs=1e-6)


@given(st.floats(-1e4, 1e4))
def test_wrap_angle_lands_in_minus_pi_pi_and_differs_by_whole_turns(angle):
    wrapped = float(wrap_angle(np.array([angle]))[0])
    assert -math.pi <= wrapped < math.pi
    turns = (angle - wrapped) / (2 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-9)
    if -math.pi <= angle < math.pi - 1e-12:
        assert wrapped == pytest.approx(angle, abs=1e-12)


# -- the line follower --------------------------------------------------------------------------


AUTHORS_GAINS = ControllerConfig()
MAX_STEER_RAD = math.radians(30.0)


def fly_onto_lane(offset_m, heading_rad, v=50.0, duration_s=400.0, dt=0.1,
                  config=AUTHORS_GAINS, wheelbase=15.0, max_steer=MAX_STEER_RAD):
    """Closed loop with a perfect estimate (estimate = truth); lane y = 0, eastbound."""
    pose = np.array([[0.0, offset_m, heading_rad]])
    lane = np.zeros(1)
    speed = np.array([v])
    steps = round(duration_s / dt)
    track = np.empty((steps + 1, 3))
    steers = np.empty(steps)
    track[0] = pose[0]
    for k in range(steps):
        steer = steering(pose, lane, config, max_steer)
        steers[k] = steer[0]
        pose = advance(pose, speed, yaw_rate(speed, steer, wheelbase), dt)
        track[k + 1] = pose[0]
    return np.arange(steps + 1) * dt, track, steers


def linear_poles(v, config, wheelbase):
    """Roots of s^2 + (v kh / L) s + v^2 kd / L, the small-angle closed loop e'' = v theta'."""
    a, b = v * config.kh / wheelbase, v**2 * config.kd_per_m / wheelbase
    disc = math.sqrt(a * a - 4 * b)
    return (-a + disc) / 2, (-a - disc) / 2


@pytest.mark.parametrize(("offset_m", "heading_deg"), [(200.0, 10.0), (-200.0, 10.0),
                                                       (200.0, -10.0)])
def test_the_controller_brings_the_bicycle_onto_its_lane(offset_m, heading_deg):
    v, config, wheelbase = 50.0, ControllerConfig(), 15.0
    slow, fast = linear_poles(v, config, wheelbase)
    assert fast < slow < 0  # overdamped with the authors' gains
    e0, de0 = offset_m, v * math.radians(heading_deg)
    b = (de0 - slow * e0) / (fast - slow)
    a = e0 - b
    threshold_m = 1.0
    settle_s = math.log(abs(a) / threshold_m) / -slow
    t, track, steers = fly_onto_lane(offset_m, math.radians(heading_deg), v=v,
                                     duration_s=1.3 * settle_s)
    cross, heading = track[:, 1], wrap_angle(track[:, 2])
    late = t >= 1.1 * settle_s
    assert np.abs(cross[late]).max() < threshold_m
    assert np.abs(heading[late]).max() < 1e-3
    # No overshoot: the linear solution a e^(slow t) + b e^(fast t) never changes sign here.
    side = np.sign(offset_m)
    assert (side * cross).min() > -0.05 * abs(offset_m)
    # The simulated error follows the linear prediction, and decays at the slow pole's rate.
    linear = a * np.exp(slow * t) + b * np.exp(fast * t)
    assert np.abs(cross - linear).max() < 0.03 * abs(offset_m)
    window = (t > 0.3 * settle_s) & (t < 0.9 * settle_s)
    rate = np.polyfit(t[window], np.log(np.abs(cross[window])), 1)[0]
    assert rate == pytest.approx(slow, rel=0.05)
    assert np.abs(steers).max() < np.deg2rad(30.0)


def test_steering_is_the_gain_law_clipped_at_the_limit():
    config = ControllerConfig(kd_per_m=0.001, kh=2.0)
    limit = np.deg2rad(25.0)
    estimate = np.array([[0.0, 30.0, 0.05], [0.0, -30.0, -0.05], [0.0, 1e5, 0.0],
                         [0.0, -1e5, 0.0], [5.0, 12.0, 0.2 + 2 * np.pi], [5.0, 12.0, 0.2]])
    lane = np.array([10.0, 10.0, 0.0, 0.0, 0.0, 0.0])
    got = steering(estimate, lane, config, limit)
    assert got[0] == pytest.approx(-0.001 * 20.0 - 2.0 * 0.05)
    assert got[1] == pytest.approx(-0.001 * -40.0 - 2.0 * -0.05)
    assert got[2] == -limit and got[3] == limit
    assert got[4] == pytest.approx(got[5])
    assert np.abs(got).max() <= limit


def test_per_uav_values_are_one_for_all_or_one_each():
    np.testing.assert_array_equal(per_uav(2.5, 3), [2.5])
    np.testing.assert_array_equal(per_uav([1, 2, 3], 3), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="one value or 3"):
        per_uav([1.0, 2.0], 3)
    pose = np.zeros((3, 3))
    np.testing.assert_array_equal(advance(pose, 10.0, 0.0, 1.0)[:, 0], [10.0, 10.0, 10.0])
    with pytest.raises(ValueError, match="one value or 3"):
        advance(pose, np.ones(2), 0.0, 1.0)


def test_a_saturated_turn_still_converges():
    _, track, steers = fly_onto_lane(3000.0, math.radians(20.0), duration_s=700.0)
    assert np.abs(steers).max() == pytest.approx(np.deg2rad(30.0))
    assert abs(track[-1, 1]) < 1.0


# -- reference lanes and speeds -----------------------------------------------------------------


def test_lanes_are_one_km_apart_start_together_and_are_centred():
    config = TrajectoryConfig()
    lanes = make_lanes(config, 8, west_m=-2000.0, centre_y_m=40000.0,
                       rng=np.random.default_rng(0))
    np.testing.assert_array_equal(lanes.start_xy_m[:, 0], -2000.0 + config.start_margin_m)
    np.testing.assert_allclose(np.diff(lanes.lane_y_m), 1000.0)
    assert lanes.lane_y_m.mean() == pytest.approx(40000.0)
    other = make_lanes(config.model_copy(update={"lane_spacing_m": 250.0}), 3, 0.0, 0.0,
                       np.random.default_rng(0))
    np.testing.assert_allclose(other.lane_y_m, [-250.0, 0.0, 250.0])


def test_reference_speed_is_50_plus_10_sin_005_t_plus_phi():
    lanes = make_lanes(TrajectoryConfig(), 6, 0.0, 0.0, np.random.default_rng(7))
    phi = lanes.speed_phase_rad
    for t in (0.0, 3.7, 100.0, 3599.9):
        np.testing.assert_allclose(lanes.speed_mps(t), 50.0 + 10.0 * np.sin(0.05 * t + phi),
                                   rtol=1e-14)
    assert len(set(phi)) == 6
    times = np.arange(0, 3600, 0.1)
    flown = np.array([lanes.speed_mps(s) for s in times]).sum(axis=0) * 0.1
    # The map-size check's bound, mean T + 2 A / w, holds for every phase.
    assert flown.max() <= max_along_track_m(TrajectoryConfig(), 3600.0) + 1.0


def test_speed_phases_are_uniform_on_zero_two_pi():
    phi = make_lanes(TrajectoryConfig(), 2000, 0.0, 0.0, np.random.default_rng(11)
                     ).speed_phase_rad
    assert phi.min() >= 0.0 and phi.max() < 2 * np.pi
    assert stats.kstest(phi, stats.uniform(0, 2 * np.pi).cdf).pvalue > 1e-3


@settings(max_examples=20, deadline=None)
@given(mean=st.floats(5.0, 200.0), fraction=st.floats(0.0, 0.99), freq=st.floats(0.0, 1.0))
def test_configured_speed_parameters_are_used(mean, fraction, freq):
    config = TrajectoryConfig(speed_mean_mps=mean, speed_amplitude_mps=fraction * mean,
                              speed_frequency_radps=freq)
    lanes = make_lanes(config, 3, 0.0, 0.0, np.random.default_rng(0))
    t = 12.0
    np.testing.assert_allclose(
        lanes.speed_mps(t), mean + fraction * mean * np.sin(freq * t + lanes.speed_phase_rad))
    assert lanes.speed_mps(t).min() > 0
