"""One packet's entries as the filters' inputs (compiled: it runs for every packet filtered)."""

import math

import numba
import numpy as np

from coopnav.estimation.likelihoods import reading_factor


@numba.njit(cache=True)
def filter_inputs(n, latest, held, range_sigma):
    """The inputs of one filter step from the entries ``held`` of a packet (possibly none)
    and the entries ``latest`` of the newest complete packet, whose odometry stands in for the
    entries never received; both arrays of :data:`coopnav.comms.ENTRY_DTYPE`, and
    ``range_sigma`` ``(n,)`` each UAV's range sigma.

    Returns
    -------
    group_speed, group_yaw_rate
        ``(n,)`` odometry of every UAV: its entry's, else the newest complete packet's, else
        NaN.
    readings
        ``(n,)`` magnetic readings, NaN where no entry is held.
    pairs, ranges, sigma
        ``(P, 2)`` the ranged pairs (i < j, in order) from whichever of the two partners'
        entries is held (both hold the same range), their ranges, and the larger of the two
        partners' ``range_sigma``.
    """
    group_speed = np.full(n, np.nan)
    group_yaw_rate = np.full(n, np.nan)
    readings = np.full(n, np.nan)
    for k in range(latest.size):
        group_speed[latest.uav[k]] = latest.speed_mps[k]
        group_yaw_rate[latest.uav[k]] = latest.yaw_rate_rps[k]
    ranged = np.full((n, n), np.nan)
    for k in range(held.size):
        i = held.uav[k]
        group_speed[i] = held.speed_mps[k]
        group_yaw_rate[i] = held.yaw_rate_rps[k]
        readings[i] = held.magnetic_nt[k]
        j = held.partner[k]
        if j >= 0 and math.isfinite(held.range_m[k]):
            ranged[min(i, j), max(i, j)] = held.range_m[k]
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            if math.isfinite(ranged[i, j]):
                count += 1
    pairs = np.empty((count, 2), dtype=np.int64)
    ranges = np.empty(count)
    sigma = np.empty(count)
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            if math.isfinite(ranged[i, j]):
                pairs[count, 0] = i
                pairs[count, 1] = j
                ranges[count] = ranged[i, j]
                sigma[count] = max(range_sigma[i], range_sigma[j])
                count += 1
    return group_speed, group_yaw_rate, readings, pairs, ranges, sigma


@numba.njit(cache=True)
def usable_readings(rel_xy, readings, sigma):
    """The magnetic readings a particle filter can weigh by: finite, of a UAV whose relative
    position is finite, with a sigma > 0.

    Parameters
    ----------
    rel_xy
        ``(N, 2)`` position of every UAV relative to the filtering one, m.
    readings
        ``(N,)`` readings, nT.
    sigma
        ``(N,)`` their sigmas, nT.

    Returns
    -------
    rel_xy, readings, sigma, uavs
        The usable ones, in order, as new contiguous arrays ``(K, 2)``, ``(K,)``, ``(K,)``,
        and ``(K,)`` int64 the UAV of each.
    """
    n = readings.size
    keep = np.empty(n, dtype=np.bool_)
    for j in range(n):
        keep[j] = (math.isfinite(readings[j]) and math.isfinite(rel_xy[j, 0])
                   and math.isfinite(rel_xy[j, 1]) and sigma[j] > 0.0)
    count = int(keep.sum())
    used_rel = np.empty((count, 2))
    used_readings = np.empty(count)
    used_sigma = np.empty(count)
    uavs = np.empty(count, dtype=np.int64)
    k = 0
    for j in range(n):
        if keep[j]:
            used_rel[k, 0] = rel_xy[j, 0]
            used_rel[k, 1] = rel_xy[j, 1]
            used_readings[k] = readings[j]
            used_sigma[k] = sigma[j]
            uavs[k] = j
            k += 1
    return used_rel, used_readings, used_sigma, uavs


@numba.njit(cache=True)
def weighing_inputs(rel_xy, readings, sigma, sigma_scale, likelihood):
    """:func:`usable_readings`, with each usable reading's likelihood factor in place of its
    sigma: ``factor(sigma_scale * sigma, dof)`` of the likelihood whose parameter record
    ``likelihood`` is (:mod:`coopnav.estimation.likelihoods`)."""
    used_rel, used_readings, used_sigma, uavs = usable_readings(rel_xy, readings, sigma)
    factors = np.empty(used_sigma.size)
    for k in range(used_sigma.size):
        factors[k] = reading_factor(likelihood, sigma_scale * used_sigma[k])
    return used_rel, used_readings, factors, uavs
