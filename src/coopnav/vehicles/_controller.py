"""Line-following controller on the estimated pose (docs/method.md section 5, the authors'
gains)."""

import math

import numba
import numpy as np
from numpy.typing import NDArray

from coopnav.config import ControllerConfig
from coopnav.vehicles._bicycle import per_uav


def wrap_angle(angle_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles wrapped into [-pi, pi)."""
    return np.asarray((angle_rad + np.pi) % (2.0 * np.pi) - np.pi)


@numba.njit(cache=True)
def wrap_one(angle):
    """One angle wrapped into [-pi, pi), as :func:`wrap_angle`, for compiled loops."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def steering(estimate: NDArray[np.float64], lane_y_m: NDArray[np.float64],
             config: ControllerConfig, max_steer_rad: float) -> NDArray[np.float64]:
    """Steering angles (rad) that bring each UAV onto its eastbound lane.

    ``steer = -kd * cross_track - kh * heading_error``, with the cross-track distance
    ``y_est - lane_y`` (m, left of the lane positive) and the heading error against east
    (wrapped by :func:`wrap_one`), clipped to +-``max_steer_rad``.
    """
    estimate = np.ascontiguousarray(estimate, dtype=np.float64)
    out = np.empty(estimate.shape[0])
    _steering(estimate, per_uav(lane_y_m, out.size), float(config.kd_per_m), float(config.kh),
              float(max_steer_rad), out)
    return out


@numba.njit(cache=True)
def _steering(estimate, lane_y, kd, kh, max_steer, out):
    for i in range(out.size):
        command = -kd * (estimate[i, 1] - lane_y[i % lane_y.size]) - kh * wrap_one(estimate[i, 2])
        # min and max as np.clip: NaN stays NaN.
        out[i] = command if math.isnan(command) else min(max(command, -max_steer), max_steer)
