"""The paper's motion model (Yang et al., 2020, eq. 6; docs/method.md section 3), once.

Over one odometry sample of length ``Ts`` with measured speed ``v`` and yaw rate ``w``, a
pose ``(x, y, th)`` (m, m, rad) turns first and then moves along its new heading::

    th_k = th_{k-1} + Ts w_k
    x_k  = x_{k-1}  + Ts v_k cos(th_k)
    y_k  = y_{k-1}  + Ts v_k sin(th_k)

with the displacement rounded as ``(Ts v) cos(th_k)``, so that every caller gets the same
bits. Its Jacobians, with ``(dx, dy) = Ts v (cos th_k, sin th_k)`` the displacement::

    F = d(x, y, th)_k / d(x, y, th)_{k-1} = [[1, 0, -dy], [0, 1, dx], [0, 0, 1]]
    G = d(x, y, th)_k / d(v, w)           = [[Ts cos th_k, -Ts dy],
                                             [Ts sin th_k,  Ts dx],
                                             [0,            Ts   ]]

The compiled helpers are for kernels: :func:`turned` and :func:`moved` apart, so that a loop
over a block of particles can take the sines and cosines of the whole block between them
(:func:`coopnav.estimation.kernels.propagate`), :func:`step` for a whole pose, and
:func:`jacobian_blocks` for one UAV's ``F`` and ``G``. :func:`step_arrays` and
:func:`jacobians` are the NumPy versions.

Used by the dead reckoning (:mod:`coopnav.estimation.dead_reckoning`), the EKF's
prediction and its error covariance (:mod:`coopnav.estimation._ekf_kernels`,
:mod:`coopnav.estimation.ekf`), the odometry log that carries estimates to the present
(:mod:`coopnav.estimation._odometry_log`) and the particles' propagation (eq. 13, eq. 6 per
particle: :mod:`coopnav.estimation.kernels`, :mod:`coopnav.estimation.reference`).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray


@numba.njit(cache=True, inline="always")
def turned(heading, yaw_rate, dt):
    """The heading after one sample, ``th + Ts w`` (eq. 6), rad; not wrapped."""
    return heading + dt * yaw_rate


@numba.njit(cache=True, inline="always")
def displacement(speed, dt, cos_h, sin_h):
    """``(dx, dy) = (Ts v) (cos th_k, sin th_k)`` (eq. 6), m, given the new heading's
    cosine and sine."""
    travel = dt * speed
    return travel * cos_h, travel * sin_h


@numba.njit(cache=True, inline="always")
def moved(x, y, speed, dt, cos_h, sin_h):
    """The position after one sample, ``(x + dx, y + dy)`` (eq. 6), m, given the new
    heading's cosine and sine (:func:`displacement`)."""
    dx, dy = displacement(speed, dt, cos_h, sin_h)
    return x + dx, y + dy


@numba.njit(cache=True, inline="always")
def step(x, y, heading, speed, yaw_rate, dt):
    """The pose ``(x, y, th)`` after one sample (eq. 6): :func:`turned`, then :func:`moved`."""
    heading = turned(heading, yaw_rate, dt)
    x, y = moved(x, y, speed, dt, math.cos(heading), math.sin(heading))
    return x, y, heading


@numba.njit(cache=True, inline="always")
def jacobian_blocks(speed, dt, cos_h, sin_h, F, G):
    """One UAV's Jacobians of eq. 6 into ``F`` ``(3, 3)`` (w.r.t. the pose) and ``G``
    ``(3, 2)`` (w.r.t. the odometry ``(v, w)``), given the new heading's cosine and sine."""
    dx, dy = displacement(speed, dt, cos_h, sin_h)
    F[:] = 0.0
    F[0, 0] = 1.0
    F[1, 1] = 1.0
    F[2, 2] = 1.0
    F[0, 2] = -dy
    F[1, 2] = dx
    G[0, 0] = dt * cos_h
    G[1, 0] = dt * sin_h
    G[2, 0] = 0.0
    G[0, 1] = -dt * dy
    G[1, 1] = dt * dx
    G[2, 1] = dt


def step_arrays(x: ArrayLike, y: ArrayLike, heading: ArrayLike, speed: ArrayLike,
                yaw_rate: ArrayLike, dt: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`step` on arrays (broadcast together): the new ``(x, y, heading)``.

    NumPy's sine and cosine may differ from the C library's, which the compiled helpers
    use, in the last bit.
    """
    heading = np.asarray(heading, dtype=np.float64) + dt * np.asarray(yaw_rate, np.float64)
    travel = dt * np.asarray(speed, dtype=np.float64)
    return (np.asarray(x, dtype=np.float64) + travel * np.cos(heading),
            np.asarray(y, dtype=np.float64) + travel * np.sin(heading), heading)


def jacobians(heading: ArrayLike, speed: ArrayLike, yaw_rate: ArrayLike, dt: float
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Jacobians of eq. 6 for each of ``N`` UAVs, from the headings before the step.

    Parameters
    ----------
    heading
        ``(N,)`` headings before the step, rad.
    speed, yaw_rate
        ``(N,)`` measured speed (m/s) and yaw rate (rad/s) of the step.
    dt
        Step length, s.

    Returns
    -------
    F_blocks
        ``(N, 3, 3)`` ``d pose_k / d pose_{k-1}``: the diagonal blocks of the group's ``F``.
    G_blocks
        ``(N, 3, 2)`` ``d pose_k / d(v, w)``: the diagonal blocks of the group's ``G``.
    """
    new_heading = np.asarray(heading, dtype=np.float64) + dt * np.asarray(yaw_rate, np.float64)
    cos_h, sin_h = np.cos(new_heading), np.sin(new_heading)
    travel = dt * np.asarray(speed, dtype=np.float64)
    dx, dy = travel * cos_h, travel * sin_h
    n = new_heading.size
    F_blocks = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    F_blocks[:, 0, 2] = -dy
    F_blocks[:, 1, 2] = dx
    G_blocks = np.zeros((n, 3, 2))
    G_blocks[:, 0, 0] = dt * cos_h
    G_blocks[:, 1, 0] = dt * sin_h
    G_blocks[:, 0, 1] = -dt * dy
    G_blocks[:, 1, 1] = dt * dx
    G_blocks[:, 2, 1] = dt
    return F_blocks, G_blocks
