"""The cooperative estimator's log of recent odometry: kept by radio step, in order, grown."""

import numpy as np
import pytest

from coopnav.estimation._odometry_log import OdometryLog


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
    (speed, yaw_rate), steps = log.since(90)
    np.testing.assert_array_equal(steps, np.repeat(np.arange(90, 100), 2))
    np.testing.assert_array_equal(speed, np.concatenate([samples(k)[0] for k in range(90, 100)]))
    np.testing.assert_array_equal(yaw_rate, -speed)
    with pytest.raises(KeyError, match="no longer kept"):
        log.at(log.oldest - 1)
    with pytest.raises(ValueError, match="steps come in order"):
        log.add(101, *samples(101))
