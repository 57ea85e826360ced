"""Kinematic bicycle model in the plane (Corke, Robotics, Vision and Control, 2017, sec. 4.1)."""

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Below this |yaw rate * dt| (rad) the exact arc is replaced by its series, avoiding 0/0.
STRAIGHT_TURN_RAD = 1e-9


def yaw_rate(speed_mps: NDArray[np.float64], steer_rad: NDArray[np.float64],
             wheelbase_m: float) -> NDArray[np.float64]:
    """Yaw rate (rad/s) of a bicycle: v tan(steer) / L."""
    return np.asarray(speed_mps * np.tan(steer_rad) / wheelbase_m)


def advance(pose: NDArray[np.float64], speed_mps: NDArray[np.float64],
            yaw_rate_rps: NDArray[np.float64], dt_s: float | NDArray[np.float64],
            ) -> NDArray[np.float64]:
    """Poses after ``dt_s`` at constant speed and yaw rate: the exact circular arc.

    Parameters
    ----------
    pose
        ``(N, 3)`` array of x (m, east), y (m, north), heading (rad, from east, counter-clockwise).
    speed_mps, yaw_rate_rps
        ``(N,)`` speed and yaw rate held over the step.
    dt_s
        Step length in seconds, one for all or ``(N,)``.
    """
    pose = np.ascontiguousarray(pose, dtype=np.float64)
    n = len(pose)
    out = np.empty(pose.shape)
    _advance(pose, per_uav(speed_mps, n), per_uav(yaw_rate_rps, n), per_uav(dt_s, n), out)
    return out


def per_uav(values: ArrayLike, n: int) -> NDArray[np.float64]:
    """``values`` as a 1-D float64 array for a compiled loop over ``n`` UAVs, which reads
    element ``i % size``: ``(n,)``, or one value for all.

    Raises
    ------
    ValueError
        Neither one value nor ``n``.
    """
    out = np.ascontiguousarray(values, dtype=np.float64).ravel()
    if out.size not in (1, n):
        raise ValueError(f"need one value or {n} (one per UAV), got {out.size}")
    return out


@numba.njit(cache=True)
def _advance(pose, speed, yaw_rate, dt, out):
    for i in range(pose.shape[0]):
        step_s = dt[i % dt.size]
        turn = yaw_rate[i % yaw_rate.size] * step_s
        # Chord of the arc: dt * v * sinc(turn / 2), along the mean heading; exact for any turn.
        if abs(turn) < STRAIGHT_TURN_RAD:
            chord_factor = 1.0 - turn * turn / 24.0
        else:
            chord_factor = math.sin(turn / 2.0) / (turn / 2.0)
        chord = speed[i % speed.size] * step_s * chord_factor
        mid = pose[i, 2] + turn / 2.0
        out[i, 0] = pose[i, 0] + chord * math.cos(mid)
        out[i, 1] = pose[i, 1] + chord * math.sin(mid)
        out[i, 2] = pose[i, 2] + turn
