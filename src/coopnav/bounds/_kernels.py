"""Compiled loops of the bound's recursion (:mod:`coopnav.bounds._pcrb`): one UAV's
transition over an odometry step (eq. 24), the UAVs' own blocks carried over the steps
between radio steps, and the time update of the whole covariance by a block-diagonal
transition, in place."""

import math

import numba
import numpy as np

from coopnav.estimation import motion


@numba.njit(cache=True)
def uav_transition(heading, speed, yaw_rate, dt, var_v, var_w, F, Q):
    """One UAV's transition ``F`` and process noise ``Q`` ``(5, 5)`` over one odometry step
    (eq. 24), in place: eq. 6's Jacobians at the true heading before the step, speed and yaw
    rate on the pose, ``-G`` from the biases ``(b_v, b_w)`` (the odometry measures ``v + b_v
    + n_v``), ``Q = G diag(var_v, var_w) G'``."""
    pose_f = np.empty((3, 3))
    pose_g = np.empty((3, 2))
    new_heading = motion.turned(heading, yaw_rate, dt)
    motion.jacobian_blocks(speed, dt, math.cos(new_heading), math.sin(new_heading),
                           pose_f, pose_g)
    F[:] = 0.0
    Q[:] = 0.0
    for a in range(5):
        F[a, a] = 1.0
    for a in range(3):
        for b in range(3):
            F[a, b] = pose_f[a, b]
            Q[a, b] = pose_g[a, 0] * var_v * pose_g[b, 0] + pose_g[a, 1] * var_w * pose_g[b, 1]
        F[a, 3] = -pose_g[a, 0]
        F[a, 4] = -pose_g[a, 1]


@numba.njit(cache=True)
def carry_blocks(heading, speed, yaw_rate, dt, var_v, var_w, blocks, chain, chain_noise,
                 position_var, heading_var):
    """Carry over the steps ``t`` of ``heading``, ``speed``, ``yaw_rate`` ``(T, N)`` every
    UAV's own block ``blocks`` ``(N, 5, 5)`` (``F P F' + Q``), the steps' product ``chain``
    (``F chain``) and their noise carried along ``chain_noise`` (``F C F' + Q``), in place;
    writes each UAV's position variance ``P_xx + P_yy`` and heading variance after step ``t``
    into row ``t`` of ``position_var`` and ``heading_var`` ``(T, N)``."""
    F = np.empty((5, 5))
    Q = np.empty((5, 5))
    for t in range(speed.shape[0]):
        for i in range(speed.shape[1]):
            uav_transition(heading[t, i], speed[t, i], yaw_rate[t, i], dt, var_v[i], var_w[i],
                           F, Q)
            blocks[i] = F @ blocks[i] @ F.T + Q
            chain_noise[i] = F @ chain_noise[i] @ F.T + Q
            chain[i] = F @ chain[i]
            position_var[t, i] = blocks[i, 0, 0] + blocks[i, 1, 1]
            heading_var[t, i] = blocks[i, 2, 2]


@numba.njit(cache=True)
def block_congruence(cov, blocks, moving):
    """``P <- F P F'`` in place, ``F`` block-diagonal with ``blocks`` ``(N, b, b)`` on the
    first ``N b`` states and the identity on the rest of ``cov`` ``(S, S)``; only the first
    ``moving`` rows of each block differ from the identity's (eq. 24: the biases are
    constants), and only those are computed."""
    n, b = blocks.shape[0], blocks.shape[1]
    size = cov.shape[0]
    tmp = np.empty(b)
    for i in range(n):
        first = i * b
        for k in range(size):
            for a in range(moving):
                total = 0.0
                for c in range(b):
                    total += blocks[i, a, c] * cov[first + c, k]
                tmp[a] = total
            for a in range(moving):
                cov[first + a, k] = tmp[a]
    for k in range(size):
        for j in range(n):
            first = j * b
            for a in range(moving):
                total = 0.0
                for c in range(b):
                    total += cov[k, first + c] * blocks[j, a, c]
                tmp[a] = total
            for a in range(moving):
                cov[k, first + a] = tmp[a]
