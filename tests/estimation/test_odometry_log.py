"""The cooperative estimator's log of recent odometry: kept by radio step, in order, grown."""

import numpy as np
import pytest

from coopnav.estimation._odometry_log import OdometryLog
from coopnav.estimation.dead_reckoning import motion_model


def samples(step: int) -> tuple[np.ndarray, np.ndarray]:
    speed = step + np.arange(6.0).reshape(2, 3)
    return speed, -speed


def test_steps_come_back_as_they_went_in_through_growth():
    log = OdometryLog()
    for step in range(100):
        log.add(step, *samples(step))
        if step % 7 == 6:
            log.forget_through(step - 40)
    assert log.oldest == 97 - 40 + 1  # the last forget was at step 97
    for step in range(log.oldest, 100):
        np.testing.assert_array_equal(log.at(step), np.stack(samples(step)))
    with pytest.raises(KeyError, match="no longer kept"):
        log.at(log.oldest - 1)
    with pytest.raises(ValueError, match="steps come in order"):
        log.add(101, *samples(101))


def test_reckoning_is_the_motion_model_from_each_uavs_step():
    rng = np.random.default_rng(1)
    log = OdometryLog()
    odometry = [(rng.uniform(40, 60, (2, 3)), rng.normal(0, 0.05, (2, 3))) for _ in range(30)]
    for step, (speed, yaw_rate) in enumerate(odometry):
        log.add(step, speed, yaw_rate)
    log.forget_through(9)
    start = rng.normal(0, 100, (3, 3))
    after = np.array([12, 29, 3])  # 3 is forgotten: that UAV starts from the oldest kept (10)
    got = log.reckon(start, after, 0.1)
    for uav, first in enumerate([13, 30, 10]):
        pose = start[uav:uav + 1]
        for speed, yaw_rate in odometry[first:]:
            for k in range(2):
                pose = motion_model(pose, speed[k, uav:uav + 1], yaw_rate[k, uav:uav + 1], 0.1)
        np.testing.assert_allclose(got[uav], pose[0], rtol=1e-13, atol=1e-9)
    np.testing.assert_array_equal(got[1], start[1])
