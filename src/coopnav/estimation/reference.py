"""Plain NumPy versions of :mod:`coopnav.estimation.kernels`, for tests and benchmarks.

Written from the equations, independently of the compiled code (their own bilinear
interpolation included), vectorized over particles; slow but easy to check by eye.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def bilinear(values: NDArray[np.floating], x0: float, y0: float, inv_dx: float, inv_dy: float,
             x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bilinear interpolation of a grid (rows = y) at points; NaN off the grid."""
    ny, nx = values.shape
    u = (x - x0) * inv_dx
    v = (y - y0) * inv_dy
    inside = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
    i = np.minimum(np.where(inside, u, 0).astype(np.intp), nx - 2)
    j = np.minimum(np.where(inside, v, 0).astype(np.intp), ny - 2)
    tx = u - i
    ty = v - j
    grid = np.asarray(values, dtype=np.float64)
    bottom = grid[j, i] + tx * (grid[j, i + 1] - grid[j, i])
    top = grid[j + 1, i] + tx * (grid[j + 1, i + 1] - grid[j + 1, i])
    return np.where(inside, bottom + ty * (top - bottom), np.nan)


def _residuals(px: NDArray[np.float64], py: NDArray[np.float64],
               cos_gamma: NDArray[np.float64], sin_gamma: NDArray[np.float64],
               rel_xy: NDArray[np.float64], readings: NDArray[np.float64],
               values: NDArray[np.floating], x0: float, y0: float, inv_dx: float,
               inv_dy: float) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """``(M, N')`` reading minus map at each particle's prediction of every UAV with a
    reading, and the ``(N,)`` mask of those UAVs."""
    used = ~np.isnan(readings)
    rx = rel_xy[used, 0][None, :]
    ry = rel_xy[used, 1][None, :]
    cos_g = cos_gamma[:, None]
    sin_g = sin_gamma[:, None]
    xj = px[:, None] + cos_g * rx - sin_g * ry
    yj = py[:, None] + sin_g * rx + cos_g * ry
    return readings[used][None, :] - bilinear(values, x0, y0, inv_dx, inv_dy, xj, yj), used


def log_likelihood(px: NDArray[np.float64], py: NDArray[np.float64],
                   cos_gamma: NDArray[np.float64], sin_gamma: NDArray[np.float64],
                   rel_xy: NDArray[np.float64],
                   readings: NDArray[np.float64], inv_two_sigma2: NDArray[np.float64],
                   values: NDArray[np.floating], x0: float, y0: float,
                   inv_dx: float, inv_dy: float) -> NDArray[np.float64]:
    """:func:`coopnav.estimation.kernels.log_likelihood`, returning ``(M,)``."""
    residual, used = _residuals(px, py, cos_gamma, sin_gamma, rel_xy, readings, values, x0,
                                y0, inv_dx, inv_dy)
    total = -(residual * residual * inv_two_sigma2[used][None, :]).sum(axis=1)
    return np.where(np.isnan(total), -np.inf, total)


def log_likelihood_student_t(px: NDArray[np.float64], py: NDArray[np.float64],
                             cos_gamma: NDArray[np.float64], sin_gamma: NDArray[np.float64],
                             rel_xy: NDArray[np.float64], readings: NDArray[np.float64],
                             inv_nu_sigma2: NDArray[np.float64], half_nu_plus_one: float,
                             values: NDArray[np.floating], x0: float, y0: float,
                             inv_dx: float, inv_dy: float) -> NDArray[np.float64]:
    """:func:`coopnav.estimation.kernels.log_likelihood_student_t`, returning ``(M,)``."""
    residual, used = _residuals(px, py, cos_gamma, sin_gamma, rel_xy, readings, values, x0,
                                y0, inv_dx, inv_dy)
    terms = np.log1p(residual * residual * inv_nu_sigma2[used][None, :])
    total = -half_nu_plus_one * terms.sum(axis=1)
    return np.where(np.isnan(total), -np.inf, total)


_MASK = 2**64 - 1
_GOLDEN_GAMMA = 0x9E3779B97F4A7C15


def _splitmix(state: int) -> int:
    """SplitMix64's output of a state (Steele, Lea and Flood, 2014), in Python integers."""
    z = state & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def normal_draw(key: int, draw: int) -> float:
    """:func:`coopnav.estimation.kernels.normal_draw`, one number at a time in plain Python:
    the 128-layer ziggurat (Marsaglia and Tsang, 2000) on SplitMix64 counters."""
    from coopnav.estimation.kernels import DRAW_STRIDE, ZIGGURAT_F, ZIGGURAT_X

    r = float(ZIGGURAT_X[1])
    counters = iter(range(draw * DRAW_STRIDE + 1, (draw + 1) * DRAW_STRIDE))

    def bits() -> int:
        return _splitmix(key + next(counters) * _GOLDEN_GAMMA)

    def open_unit() -> float:
        return ((bits() >> 11) + 0.5) * 2.0**-53

    while True:
        word = bits()
        layer, negative = word & 127, bool((word >> 7) & 1)
        z = (word >> 11) * 2.0**-53 * float(ZIGGURAT_X[layer])
        if z < ZIGGURAT_X[layer + 1]:
            break
        if layer == 0:
            a = -np.log(open_unit()) / r
            if 2.0 * -np.log(open_unit()) > a * a:
                z = r + a
                break
            continue
        y = ZIGGURAT_F[layer] + open_unit() * (ZIGGURAT_F[layer + 1] - ZIGGURAT_F[layer])
        if y < np.exp(-0.5 * z * z):
            break
    return -z if negative else z


def standard_normals(key: int, rows: int, m: int) -> NDArray[np.float64]:
    """:func:`coopnav.estimation.kernels.standard_normals`: ``(rows, m)``, row ``d`` of
    column ``p`` being draw ``p rows + d``."""
    return np.array([[normal_draw(key, p * rows + d) for p in range(m)] for d in range(rows)])


def propagate(px: NDArray[np.float64], py: NDArray[np.float64], ph: NDArray[np.float64],
              pg: NDArray[np.float64], speed: NDArray[np.float64], yaw_rate: NDArray[np.float64],
              dt: float, noise: NDArray[np.float64], sigma_v: float, sigma_w: float,
              sigma_gamma: float) -> tuple[NDArray[np.float64], ...]:
    """:func:`coopnav.estimation.kernels.propagate`, returning new ``(x, y, heading, gamma)``."""
    x, y, heading, gamma = (np.array(a, dtype=np.float64) for a in (px, py, ph, pg))
    for k in range(speed.size):
        v = speed[k] + sigma_v * noise[2 * k]
        heading = heading + dt * (yaw_rate[k] + sigma_w * noise[2 * k + 1])
        x = x + dt * v * np.cos(heading)
        y = y + dt * v * np.sin(heading)
    if noise.shape[0] > 2 * speed.size:
        gamma = gamma + sigma_gamma * noise[2 * speed.size]
    return x, y, heading, gamma
