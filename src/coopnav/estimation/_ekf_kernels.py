"""Compiled steps of the ranging EKF (:class:`coopnav.estimation.ekf.RangingEKF`).

The filter's matrices are small (3N x 3N, N = 4 to 64) and sparse in a known way: the motion
Jacobian F is block diagonal with identity blocks but for the heading column, and a range's
Jacobian row has two nonzero 2-vectors. Written as loops over those few nonzeros, a step is a
few microseconds of arithmetic; as dense NumPy products it was a hundred microseconds of call
overhead at N = 16. The one product that is large at N = 64 (the covariance update's 3N x 3N
outer product) goes to BLAS through ``numpy.dot``.
"""

import math

import numba
import numpy as np

from coopnav.estimation import motion
from coopnav.vehicles._controller import wrap_one


@numba.njit(cache=True)
def predict(x, P, speed, yaw_rate, dt, odometry_variance, state_noise):
    """One prediction in place: ``x = f(x, u)`` (eq. 6, :mod:`coopnav.estimation.motion`),
    ``P = F P F^T + Q``, symmetrized.

    Parameters
    ----------
    x, P
        ``(3N,)`` state and ``(3N, 3N)`` covariance, updated in place.
    speed, yaw_rate
        ``(N,)`` odometry of the members.
    dt
        Step length, s.
    odometry_variance
        ``(N, 2)`` variances of speed and yaw rate: ``Q = G diag(var) G^T`` per UAV.
    state_noise
        ``(N, 3, 3)`` per-UAV Q added directly instead, or an empty ``(0, 3, 3)`` array.
    """
    n = speed.size
    m = 3 * n
    # F_a = I but for its heading column (F_a[0, 2], F_a[1, 2]); G_a (3, 2) maps (v, w).
    f0 = np.empty(n)
    f1 = np.empty(n)
    q = np.empty((n, 3, 3))
    F = np.empty((3, 3))
    G = np.empty((3, 2))
    for a in range(n):
        heading = motion.turned(x[3 * a + 2], yaw_rate[a], dt)
        c = math.cos(heading)
        s = math.sin(heading)
        motion.jacobian_blocks(speed[a], dt, c, s, F, G)
        f0[a] = F[0, 2]
        f1[a] = F[1, 2]
        x[3 * a], x[3 * a + 1] = motion.moved(x[3 * a], x[3 * a + 1], speed[a], dt, c, s)
        x[3 * a + 2] = wrap_one(heading)
        if state_noise.shape[0]:
            q[a] = state_noise[a]
        else:
            for r in range(3):
                for t in range(3):
                    q[a, r, t] = (G[r, 0] * odometry_variance[a, 0] * G[t, 0]
                                  + G[r, 1] * odometry_variance[a, 1] * G[t, 1])
    for a in range(n):
        for col in range(m):
            heading_row = P[3 * a + 2, col]
            P[3 * a, col] += f0[a] * heading_row
            P[3 * a + 1, col] += f1[a] * heading_row
    for row in range(m):
        for b in range(n):
            heading_col = P[row, 3 * b + 2]
            P[row, 3 * b] += f0[b] * heading_col
            P[row, 3 * b + 1] += f1[b] * heading_col
    for a in range(n):
        for r in range(3):
            for t in range(3):
                P[3 * a + r, 3 * a + t] += q[a, r, t]
    for row in range(m):
        for col in range(row + 1, m):
            mean = 0.5 * (P[row, col] + P[col, row])
            P[row, col] = mean
            P[col, row] = mean


@numba.njit(cache=True)
def update_ranges(x, P, first, second, z, variance, min_range, gate_threshold):
    """One batch update in place with the ranges ``z`` of pairs ``(first[k], second[k])``
    (state positions of the UAVs) of variances ``variance``. Returns the pairs skipped, whose
    predicted distance is below ``min_range``, the ranges the gate rejected (a normalized
    innovation squared above ``gate_threshold``; ``inf``: none is), and the normalized
    innovation squared of the ranges used, ``nu^T S^-1 nu`` (chi-square with as many degrees
    of freedom as ranges used, for a consistent filter).

    ``K = P H^T S^-1``, ``S = H P H^T + R``. The covariance is the Joseph form
    ``(I - K H) P (I - K H)^T + K R K^T`` multiplied out, ``P + L K^T + K L^T`` with
    ``L = K S / 2 - P H^T`` (the two agree for any ``K``): one ``3N x 3N`` product, its sum
    with its transpose added to ``P``, so ``P`` stays exactly symmetric; not a product of
    factors, so rounding may leave it indefinite where its smallest eigenvalue is below about
    ``1e-16 ||P||`` (:mod:`coopnav.estimation.ekf`).
    """
    m = x.size
    distance = np.empty(z.size)
    for k in range(z.size):
        distance[k] = math.hypot(x[3 * first[k]] - x[3 * second[k]],
                                 x[3 * first[k] + 1] - x[3 * second[k] + 1])
    defined = np.flatnonzero(distance >= min_range)
    skipped = z.size - defined.size
    if defined.size == 0:
        return skipped, 0, 0.0
    first, second = first[defined], second[defined]
    z, variance, distance = z[defined], variance[defined], distance[defined]
    count = z.size
    unit = np.empty((count, 2))
    innovation = np.empty(count)
    for k in range(count):
        i = 3 * first[k]
        j = 3 * second[k]
        unit[k, 0] = (x[i] - x[j]) / distance[k]
        unit[k, 1] = (x[i + 1] - x[j + 1]) / distance[k]
        innovation[k] = z[k] - distance[k]
    # HP = H P: row k is u . (P[p_i] - P[p_j]) over the two position rows.
    HP = np.empty((count, m))
    for k in range(count):
        i = 3 * first[k]
        j = 3 * second[k]
        for col in range(m):
            HP[k, col] = (unit[k, 0] * (P[i, col] - P[j, col])
                          + unit[k, 1] * (P[i + 1, col] - P[j + 1, col]))
    S = np.empty((count, count))
    for k in range(count):
        for t in range(count):
            i = 3 * first[t]
            j = 3 * second[t]
            S[k, t] = (unit[t, 0] * (HP[k, i] - HP[k, j])
                       + unit[t, 1] * (HP[k, i + 1] - HP[k, j + 1]))
        S[k, k] += variance[k]
    accepted = np.empty(count, dtype=np.bool_)
    for k in range(count):
        accepted[k] = innovation[k] ** 2 <= gate_threshold * S[k, k]
    rejected = count - int(accepted.sum())
    if rejected == count:
        return skipped, rejected, 0.0
    if rejected:
        keep = np.flatnonzero(accepted)
        HP = HP[keep]
        S = S[keep][:, keep]
        innovation = innovation[keep]
    # S is small and bounded below by R: its explicit inverse is well conditioned.
    S_inv = np.linalg.inv(S)
    K = np.dot(HP.T, S_inv)
    nis = np.dot(innovation, np.dot(S_inv, innovation))
    x += np.dot(K, innovation)
    for a in range(m // 3):
        x[3 * a + 2] = wrap_one(x[3 * a + 2])
    L = np.dot(K, 0.5 * S) - HP.T
    X = np.dot(L, np.ascontiguousarray(K.T))
    for row in range(m):
        for col in range(m):
            P[row, col] += X[row, col] + X[col, row]
    return skipped, rejected, nis


@numba.njit(cache=True)
def predict_group(x, P, speed, yaw_rate, dt, odometry_variance, state_noise, members, index):
    """:func:`predict` with the odometry ``(N,)`` and ``state_noise`` ``(N, 3, 3)`` (or
    ``(0, 3, 3)``) given by UAV of the whole group: ``members`` are the UAVs in the state,
    ``index`` ``(N,)`` each UAV's position there (-1: dropped); the dropped UAVs' values are
    left out."""
    if members.size == index.size:
        predict(x, P, speed, yaw_rate, dt, odometry_variance, state_noise)
        return
    if state_noise.shape[0] == index.size:
        state_noise = state_noise[members]
    predict(x, P, speed[members], yaw_rate[members], dt, odometry_variance, state_noise)


@numba.njit(cache=True)
def update_group_ranges(x, P, index, pairs, z, sigma, min_range, gate_threshold):
    """:func:`update_ranges` with ``pairs`` ``(P, 2)`` of UAV indices of the whole group
    (``index`` as in :func:`predict_group`) and the ranges' sigmas ``sigma`` ``(P,)``; a pair
    with a UAV dropped is left out. Returns the pairs left out so, then
    :func:`update_ranges`'s skipped and rejected counts and normalized innovation squared."""
    first = np.empty(z.size, dtype=np.int64)
    second = np.empty(z.size, dtype=np.int64)
    kept = np.empty(z.size, dtype=np.bool_)
    for k in range(z.size):
        first[k] = index[pairs[k, 0]]
        second[k] = index[pairs[k, 1]]
        kept[k] = first[k] >= 0 and second[k] >= 0
    left_out = z.size - int(kept.sum())
    if left_out == z.size:
        return left_out, 0, 0, 0.0
    variance = sigma * sigma
    if left_out:
        first, second, z, variance = first[kept], second[kept], z[kept], variance[kept]
    skipped, rejected, nis = update_ranges(x, P, first, second, z, variance, min_range,
                                           gate_threshold)
    return left_out, skipped, rejected, nis


@numba.njit(cache=True)
def predict_and_update(x, P, speed, yaw_rate, dt, odometry_variance, state_noise, members,
                       index, pairs, z, sigma, min_range, gate_threshold):
    """:func:`predict_group`, then :func:`update_group_ranges`, in one call (a filter step of
    the cooperative estimator); returns what the latter returns."""
    predict_group(x, P, speed, yaw_rate, dt, odometry_variance, state_noise, members, index)
    return update_group_ranges(x, P, index, pairs, z, sigma, min_range, gate_threshold)
