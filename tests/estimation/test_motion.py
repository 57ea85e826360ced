"""The paper's motion model (eq. 6) in coopnav.estimation.motion, and its users agreeing with it."""

from __future__ import annotations

import math

import numba
import numpy as np
from differences import central_difference
from numpy.typing import NDArray

from coopnav.estimation import motion
from coopnav.estimation._odometry_log import OdometryLog
from coopnav.estimation.dead_reckoning import motion_model
from coopnav.estimation.ekf import RangingEKF
from coopnav.vehicles import wrap_angle

DT_S = 0.2


def random_inputs(n: int, seed: int) -> tuple[NDArray[np.float64], ...]:
    """``(n, 3)`` poses, ``(n,)`` speeds and yaw rates: headings all round, turns both ways."""
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-5e3, 5e3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    return poses, rng.uniform(0, 70, n), rng.uniform(-0.5, 0.5, n)


def by_hand(poses: NDArray[np.float64], speed: NDArray[np.float64],
            yaw_rate: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Eq. 6 as the paper writes it, one UAV at a time in plain Python."""
    out = np.empty_like(poses)
    for i, (x, y, heading) in enumerate(poses):
        heading = heading + dt * yaw_rate[i]
        out[i] = (x + dt * speed[i] * math.cos(heading), y + dt * speed[i] * math.sin(heading),
                  heading)
    return out


@numba.njit
def block_step(poses, speed, yaw_rate, dt):
    """A particle loop's way: every heading turned, the block's cosines and sines, then every
    position moved."""
    n = poses.shape[0]
    heading = np.empty(n)
    cos_h = np.empty(n)
    sin_h = np.empty(n)
    for i in range(n):
        heading[i] = motion.turned(poses[i, 2], yaw_rate[i], dt)
    for i in range(n):
        cos_h[i] = math.cos(heading[i])
        sin_h[i] = math.sin(heading[i])
    out = np.empty_like(poses)
    for i in range(n):
        out[i, 0], out[i, 1] = motion.moved(poses[i, 0], poses[i, 1], speed[i], dt, cos_h[i],
                                            sin_h[i])
        out[i, 2] = heading[i]
    return out


@numba.njit
def compiled_jacobians(poses, speed, yaw_rate, dt):
    """:func:`coopnav.estimation.motion.jacobian_blocks` for every UAV."""
    n = poses.shape[0]
    F = np.empty((n, 3, 3))
    G = np.empty((n, 3, 2))
    for i in range(n):
        heading = motion.turned(poses[i, 2], yaw_rate[i], dt)
        motion.jacobian_blocks(speed[i], dt, math.cos(heading), math.sin(heading), F[i], G[i])
    return F, G


def test_compiled_numpy_and_hand_written_steps_agree():
    poses, speed, yaw_rate = random_inputs(200, 1)
    expected = by_hand(poses, speed, yaw_rate, DT_S)
    compiled = np.array([motion.step(*pose, v, w, DT_S)
                         for pose, v, w in zip(poses, speed, yaw_rate, strict=True)])
    np.testing.assert_array_equal(compiled, expected)
    np.testing.assert_array_equal(block_step(poses, speed, yaw_rate, DT_S), expected)
    # NumPy's sine and cosine may round differently from the C library's in the last bit.
    vectorized = np.column_stack(motion.step_arrays(poses[:, 0], poses[:, 1], poses[:, 2],
                                                    speed, yaw_rate, DT_S))
    np.testing.assert_allclose(vectorized, expected, rtol=0, atol=1e-11)
    assert np.array_equal(vectorized[:, 2], expected[:, 2])


def test_jacobians_match_central_differences():
    # Small positions: the Jacobians do not depend on them, and large ones cost the differences
    # their precision.
    poses, speed, yaw_rate = random_inputs(6, 2)
    poses[:, :2] /= 50.0
    F, G = motion.jacobians(poses[:, 2], speed, yaw_rate, DT_S)
    F_compiled, G_compiled = compiled_jacobians(poses, speed, yaw_rate, DT_S)
    np.testing.assert_allclose(F_compiled, F, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(G_compiled, G, rtol=1e-15, atol=1e-15)
    for i in range(poses.shape[0]):
        def of_pose(pose, i=i):
            return motion.step_arrays(*pose, speed[i], yaw_rate[i], DT_S)

        def of_odometry(u, i=i):
            return motion.step_arrays(*poses[i], u[0], u[1], DT_S)

        np.testing.assert_allclose(F[i], central_difference(of_pose, poses[i], 1e-5),
                                   rtol=1e-7, atol=1e-8)
        np.testing.assert_allclose(G[i], central_difference(
            of_odometry, np.array([speed[i], yaw_rate[i]]), 1e-5), rtol=1e-7, atol=1e-10)


def test_ekf_prediction_is_the_motion_model():
    poses, speed, yaw_rate = random_inputs(7, 3)
    ekf = RangingEKF(poses, 0.3, 1e-3)
    start = ekf.poses.copy()
    ekf.predict(speed, yaw_rate, DT_S)
    expected = np.array([motion.step(*pose, v, w, DT_S)
                         for pose, v, w in zip(start, speed, yaw_rate, strict=True)])
    np.testing.assert_array_equal(ekf.poses[:, :2], expected[:, :2])
    np.testing.assert_array_equal(ekf.poses[:, 2], wrap_angle(expected[:, 2]))


def test_dead_reckoning_is_the_motion_model():
    poses, speed, yaw_rate = random_inputs(9, 4)
    expected = np.array([motion.step(*pose, v, w, DT_S)
                         for pose, v, w in zip(poses, speed, yaw_rate, strict=True)])
    np.testing.assert_array_equal(motion_model(poses, speed, yaw_rate, DT_S), expected)


def test_odometry_log_reckons_with_the_motion_model():
    rng = np.random.default_rng(5)
    poses, _, _ = random_inputs(4, 5)
    log = OdometryLog()
    odometry = [(rng.uniform(0, 70, (3, 4)), rng.uniform(-0.5, 0.5, (3, 4))) for _ in range(6)]
    for step, (speed, yaw_rate) in enumerate(odometry):
        log.add(step, speed, yaw_rate)
    got = log.reckon(poses, np.full(4, -1), DT_S)
    for uav, pose in enumerate(poses):
        expected = tuple(pose)
        for speed, yaw_rate in odometry:
            for k in range(speed.shape[0]):
                expected = motion.step(*expected, speed[k, uav], yaw_rate[k, uav], DT_S)
        np.testing.assert_array_equal(got[uav], expected)
