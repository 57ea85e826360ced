"""Dead reckoning: odometry integrated with the paper's motion model (docs/method.md section 3)."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from coopnav.estimation import motion
from coopnav.estimation.base import Exchange
from coopnav.vehicles import per_uav


def motion_model(pose: NDArray[np.float64], speed_mps: NDArray[np.float64],
                 yaw_rate_rps: NDArray[np.float64], dt_s: float) -> NDArray[np.float64]:
    """One step of the paper's model (Yang et al., 2020, eq. 6;
    :mod:`coopnav.estimation.motion`), ``pose`` ``(N, 3)``::

        x_k  = x_{k-1}  + Ts v_k cos(th_{k-1} + Ts w_k)
        y_k  = y_{k-1}  + Ts v_k sin(th_{k-1} + Ts w_k)
        th_k = th_{k-1} + Ts w_k
    """
    pose = np.ascontiguousarray(pose, dtype=np.float64)
    n = len(pose)
    out = np.empty(pose.shape)
    _motion_model(pose, per_uav(speed_mps, n), per_uav(yaw_rate_rps, n), float(dt_s), out)
    return out


@numba.njit(cache=True)
def _motion_model(pose, speed, yaw_rate, dt, out):
    """:func:`motion_model` into ``out``, UAV by UAV (:func:`coopnav.estimation.motion.step`)."""
    for i in range(pose.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = motion.step(
            pose[i, 0], pose[i, 1], pose[i, 2], speed[i % speed.size],
            yaw_rate[i % yaw_rate.size], dt)


class DeadReckoning:
    """Each UAV integrates its own odometry from its known initial pose; ignores the radio."""

    name = "dead-reckoning"

    def __init__(self, initial_poses: NDArray[np.float64]) -> None:
        self._poses = np.array(initial_poses, dtype=np.float64)

    def poses(self) -> NDArray[np.float64]:
        """``(N, 3)`` current pose estimates."""
        return self._poses

    def on_odometry(self, speed_mps: NDArray[np.float64], yaw_rate_rps: NDArray[np.float64],
                    dt_s: float) -> None:
        """Integrate one odometry step."""
        self._poses = motion_model(self._poses, speed_mps, yaw_rate_rps, dt_s)

    def on_exchange(self, exchange: Exchange) -> None:
        """Dead reckoning uses no ranges or magnetic readings."""

    def on_uav_lost(self, uav: int) -> None:
        """Each UAV reckons on its own: nothing to change."""

    def diagnostics(self) -> dict[str, NDArray[np.float64] | NDArray[np.int64]]:
        """Nothing beyond the pose estimates."""
        return {}

    def ranges_by_pair(self) -> NDArray[np.int64] | None:
        """Dead reckoning uses no ranges."""
        return None

    def events(self) -> list[tuple[int, float, str]]:
        """Dead reckoning has no events."""
        return []

    def particle_cloud(self) -> NDArray[np.float64] | None:
        """Dead reckoning has no particles."""
        return None
