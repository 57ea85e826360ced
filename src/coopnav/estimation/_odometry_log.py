"""The odometry of recent radio steps, as the cooperative estimator needs it again.

The filters run s steps behind and the estimates are carried to the present by dead
reckoning, so every radio step's odometry samples are kept until no filter needs them: in a
ring of ``(steps, 2, E, N)`` (speed, yaw rate) indexed by radio step, which doubles when the
filters fall further behind than it holds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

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

    def since(self, first: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """``(2, S * E, N)`` the samples of radio steps ``first .. newest`` in time order
        (those still kept), and ``(S * E,)`` the radio step of each."""
        steps = np.arange(max(first, self.oldest), self.newest + 1)
        chosen = self._ring[steps % self._ring.shape[0]]
        samples = chosen.transpose(1, 0, 2, 3).reshape(2, -1, chosen.shape[-1])
        return samples, np.repeat(steps, chosen.shape[2])

    def forget_through(self, step: int) -> None:
        """Drop the steps up to ``step``: no filter needs them again."""
        self.oldest = max(self.oldest, step + 1)

    def _grow(self) -> None:
        old = self._ring
        self._ring = np.zeros((2 * old.shape[0], *old.shape[1:]))
        for step in range(self.oldest, self.newest + 1):
            self._ring[step % self._ring.shape[0]] = old[step % old.shape[0]]
