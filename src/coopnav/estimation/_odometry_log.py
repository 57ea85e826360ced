"""The odometry of recent radio steps, as the cooperative estimator needs it again.

The filters run s steps behind and the estimates are carried to the present by dead
reckoning, so every radio step's odometry samples are kept until no filter needs them: in a
ring of ``(steps, 2, E, N)`` (speed, yaw rate) indexed by radio step, which doubles when the
filters fall further behind than it holds.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from coopnav.estimation import motion

_INITIAL_STEPS = 16


class OdometryLog:
    """Odometry ``(E, N)`` (samples by UAV) of radio steps ``oldest .. newest``."""

    def __init__(self) -> None:
        self._ring = np.zeros((0, 2, 0, 0))
        self.oldest = 0
        self.newest = -1

    def add(self, step: int, speed_mps: NDArray[np.float64],
            yaw_rate_rps: NDArray[np.float64]) -> None:
        """Keep radio step ``step``'s samples (the step after the newest)."""
        if step != self.newest + 1:
            raise ValueError(f"radio step {step} after {self.newest}: steps come in order")
        if self._ring.shape[0] == 0:
            self._ring = np.zeros((_INITIAL_STEPS, 2, *speed_mps.shape))
        while step - self.oldest >= self._ring.shape[0]:
            self._grow()
        self._ring[step % self._ring.shape[0]] = speed_mps, yaw_rate_rps
        self.newest = step

    def at(self, step: int) -> NDArray[np.float64]:
        """``(2, E, N)``: speed and yaw rate samples of radio step ``step``."""
        if not self.oldest <= step <= self.newest:
            raise KeyError(f"odometry of radio step {step} is no longer kept")
        return self._ring[step % self._ring.shape[0]]

    def reckon(self, poses: NDArray[np.float64], after_step: NDArray[np.int64],
               dt_s: float) -> NDArray[np.float64]:
        """``(N, 3)`` poses carried by each UAV's own odometry (the paper's motion model,
        eq. 6: :func:`coopnav.estimation.motion.step`) from the end of radio step
        ``after_step[i]`` to the newest kept; a UAV with ``after_step`` below the oldest kept
        step starts from the oldest."""
        out = np.array(poses, dtype=np.float64)
        if self.newest >= 0:
            _reckon(self._ring, self.oldest, self.newest, np.asarray(after_step, np.int64),
                    float(dt_s), out)
        return out

    def forget_through(self, step: int) -> None:
        """Drop the steps up to ``step``: no filter needs them again."""
        self.oldest = max(self.oldest, step + 1)

    def _grow(self) -> None:
        old = self._ring
        self._ring = np.zeros((2 * old.shape[0], *old.shape[1:]))
        for step in range(self.oldest, self.newest + 1):
            self._ring[step % self._ring.shape[0]] = old[step % old.shape[0]]


@numba.njit(cache=True)
def _reckon(ring, oldest, newest, after_step, dt, poses):
    """:meth:`OdometryLog.reckon` in place on ``poses``, sample by sample."""
    n_samples = ring.shape[2]
    for uav in range(poses.shape[0]):
        x = poses[uav, 0]
        y = poses[uav, 1]
        heading = poses[uav, 2]
        for step in range(max(oldest, after_step[uav] + 1), newest + 1):
            slot = step % ring.shape[0]
            for k in range(n_samples):
                x, y, heading = motion.step(x, y, heading, ring[slot, 0, k, uav],
                                            ring[slot, 1, k, uav], dt)
        poses[uav, 0] = x
        poses[uav, 1] = y
        poses[uav, 2] = heading
