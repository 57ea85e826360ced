"""The group placed by the tracked UAV's filters (compiled: it runs every radio step)."""

import math

import numba


@numba.njit(cache=True)
def place_group(estimate, relative, headings, tracked, out):
    """Every UAV's pose from the tracked UAV's particle-filter ``estimate`` (x, y, heading[,
    gamma]) and its EKF's ``relative`` positions ``(N, 2)`` and ``headings`` ``(N,)``, into
    ``out`` ``(N, 3)``: ``p_t + Rot(gamma) r_j`` and ``heading_j + gamma`` (Yang et al., 2020,
    eq. 15, with the relative positions of eqs. 9 and 10), the tracked UAV itself at the
    estimate. NaN rows of the EKF stay NaN."""
    gamma = estimate[3] if estimate.size > 3 else 0.0
    c = math.cos(gamma)
    s = math.sin(gamma)
    for j in range(out.shape[0]):
        out[j, 0] = estimate[0] + c * relative[j, 0] - s * relative[j, 1]
        out[j, 1] = estimate[1] + s * relative[j, 0] + c * relative[j, 1]
        out[j, 2] = headings[j] + gamma
    out[tracked, 0] = estimate[0]
    out[tracked, 1] = estimate[1]
    out[tracked, 2] = estimate[2]
