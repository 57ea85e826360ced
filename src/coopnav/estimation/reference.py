"""The particle filter's loops in plain NumPy: the ``"numpy"`` backend
(:mod:`coopnav.estimation.backends`) and the reference the compiled kernels are tested
against.

Written from the equations, independently of the compiled code (their own bilinear
interpolation and noise stream included), vectorized over particles; slow but easy to read
and to change. Each function has the signature of its compiled twin and writes its results
in place. The noise is the compiled kernels' counter stream (SplitMix64 and the 128-layer
ziggurat, :mod:`coopnav.estimation._vector_math`): every draw's first try vectorized, the few
that need more drawn one at a time by :func:`normal_draw`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import special

from coopnav.estimation._vector_math import DRAW_STRIDE, ZIGGURAT_F, ZIGGURAT_X
from coopnav.estimation.likelihoods import of_parameters
from coopnav.estimation.motion import step_arrays

#: Cephes' ``MINLOG``: a weight below ``exp(MIN_LOG)`` of the largest is 0, as compiled.
MIN_LOG = -7.08396418532264106224e2

_MASK = 2**64 - 1
_GOLDEN_GAMMA = 0x9E3779B97F4A7C15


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


def weighing_inputs(rel_xy: NDArray[np.float64], readings: NDArray[np.float64],
                    sigma: NDArray[np.float64], sigma_scale: float, likelihood: Any
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                               NDArray[np.int64]]:
    """The usable readings (finite, of a UAV with a finite relative position, sigma > 0), in
    order, each one's factor ``factor(sigma_scale * sigma, dof)`` of the likelihood whose
    parameter record ``likelihood`` is (the Python form of its numba ``factor``), and the UAV
    of each."""
    keep = np.isfinite(readings) & np.isfinite(rel_xy).all(axis=1) & (sigma > 0.0)
    factor = of_parameters(type(likelihood)).factor.py_func
    factors = np.asarray(factor(sigma_scale * sigma[keep], likelihood.dof), dtype=np.float64)
    return (np.ascontiguousarray(rel_xy[keep]), readings[keep], factors,
            np.flatnonzero(keep).astype(np.int64))


def log_likelihood(likelihood: Any, scale: float, px: NDArray[np.float64],
                   py: NDArray[np.float64],
                   cos_gamma: NDArray[np.float64], sin_gamma: NDArray[np.float64],
                   rel_xy: NDArray[np.float64], readings: NDArray[np.float64],
                   factors: NDArray[np.float64], offsets: NDArray[np.float64],
                   offset_states: NDArray[np.int64], gains: NDArray[np.float64],
                   offsets_out: NDArray[np.float64], values: NDArray[np.floating], columns: int,
                   shift: int, x0: float, y0: float, inv_dx: float, inv_dy: float,
                   out: NDArray[np.float64]) -> None:
    """:func:`coopnav.estimation.kernels.log_likelihood`: ``-scale * sum_j cost(r_j, f_j)``
    with ``r_j`` the reading minus the map at ``(x, y) + Rot(gamma) r_j`` (eqs. 15 and 18)
    minus the particle's offset (its means ``offsets`` summed over ``offset_states[j]``, moved
    by ``gains[j] influence(r_j, f_j)`` after each reading, into ``offsets_out``), ``-inf``
    off the map, into ``out``; ``cost`` and ``influence`` those of the likelihood whose
    parameter record ``likelihood`` is, called in their Python form on whole arrays."""
    used = ~np.isnan(readings)
    rx = rel_xy[used, 0][None, :]
    ry = rel_xy[used, 1][None, :]
    cos_g = cos_gamma[:, None]
    sin_g = sin_gamma[:, None]
    xj = px[:, None] + cos_g * rx - sin_g * ry
    yj = py[:, None] + sin_g * rx + cos_g * ry
    predicted = bilinear(values[:, :columns], x0, y0, inv_dx, inv_dy, xj, yj)
    model = of_parameters(type(likelihood))
    influence = model.influence.py_func
    b_hat = np.array(offsets, dtype=np.float64)
    residual = np.empty_like(predicted)
    for k, j in enumerate(np.flatnonzero(used)):
        residual[:, k] = readings[j] - predicted[:, k] - b_hat[offset_states[j]].sum(axis=0)
        pull = influence(np.nan_to_num(residual[:, k], nan=0.0), factors[j])
        b_hat += gains[j][:, None] * pull[None, :]
    offsets_out[:] = b_hat
    cost = model.cost.py_func
    total = -cost(residual, factors[used][None, :]).sum(axis=1) * scale
    out[:] = np.where(np.isnan(total), -np.inf, total)


def propagate(px: NDArray[np.float64], py: NDArray[np.float64], ph: NDArray[np.float64],
              pg: NDArray[np.float64], trig: NDArray[np.float64], speed: NDArray[np.float64],
              yaw_rate: NDArray[np.float64], dt: float, key: np.uint64, sigma_v: float,
              sigma_w: float, sigma_gamma: float, step_gamma: bool,
              bias_v: NDArray[np.float64], bias_w: NDArray[np.float64], walk_v: float,
              walk_w: float, step_biases: bool, wide: NDArray[np.float64], wide_factor: float,
              enter: float, leave: float, step_regimes: bool) -> None:
    """:func:`coopnav.estimation.kernels.propagate`: every particle's noise regime switched,
    then the particle through the ``K`` odometry samples with its own noisy odometry less its
    biases (eq. 13, :func:`motion.step_arrays <coopnav.estimation.motion.step_arrays>`),
    then gamma's and the biases' random walks, in place."""
    rows = 2 * speed.size + 1 + (2 if step_biases else 0) + (1 if step_regimes else 0)
    noise = standard_normals(int(key), rows, px.size)
    s_v = np.full(px.size, sigma_v)
    s_w = np.full(px.size, sigma_w)
    if step_regimes:
        u = 0.5 * special.erfc(-noise[rows - 1] * math.sqrt(0.5))
        wide[:] = np.where(wide > 0.5, u >= leave, u < enter)
        s_v = np.where(wide > 0.5, sigma_v * wide_factor, sigma_v)
        s_w = np.where(wide > 0.5, sigma_w * wide_factor, sigma_w)
    x, y, heading = px, py, ph
    for k in range(speed.size):
        x, y, heading = step_arrays(x, y, heading, speed[k] - bias_v + s_v * noise[2 * k],
                                    yaw_rate[k] - bias_w + s_w * noise[2 * k + 1], dt)
    px[:], py[:], ph[:] = x, y, heading
    if speed.size:
        trig[0], trig[1] = np.cos(heading), np.sin(heading)
    if step_gamma:
        pg += sigma_gamma * noise[2 * speed.size]
        trig[2], trig[3] = np.cos(pg), np.sin(pg)
    if step_biases:
        bias_v += walk_v * noise[2 * speed.size + 1]
        bias_w += walk_w * noise[2 * speed.size + 2]


def normalize(log_prior: NDArray[np.float64], log_w: NDArray[np.float64],
              weights: NDArray[np.float64], state: NDArray[np.float64],
              means: NDArray[np.float64]) -> tuple[float, float]:
    """:func:`coopnav.estimation._normalize.normalize_in_place`: the prior added to the
    update's log-weights and the sum normalized in place; ``(log_normalizer, ess)``."""
    log_w += log_prior
    peak = float(np.max(log_w))
    if not math.isfinite(peak):
        return peak, 0.0
    shifted = log_w - peak
    w = np.where(shifted < MIN_LOG, 0.0, np.exp(np.maximum(shifted, MIN_LOG)))
    total = float(w.sum())
    log_normalizer = peak + math.log(total)
    scale = 1.0 / total
    weights[:] = w * scale
    log_w -= log_normalizer
    means[:] = (state @ w) * scale
    return log_normalizer, total * total / float((w * w).sum())


def _splitmix(state: int) -> int:
    """SplitMix64's output of a state (Steele, Lea and Flood, 2014), in Python integers."""
    z = state & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def _splitmix_array(states: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """:func:`_splitmix` of every state, in wrapping 64-bit NumPy arithmetic."""
    z = states
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def normal_draw(key: int, draw: int) -> float:
    """:func:`coopnav.estimation._vector_math.normal_draw`, one number at a time in plain
    Python: the 128-layer ziggurat (Marsaglia and Tsang, 2000) on SplitMix64 counters."""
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
    """:func:`coopnav.estimation._vector_math.standard_normals`: ``(rows, m)``, row ``d`` of
    column ``p`` being draw ``p rows + d``; the first tries vectorized, the rest by
    :func:`normal_draw`."""
    draws = (np.arange(m, dtype=np.uint64)[None, :] * np.uint64(rows)
             + np.arange(rows, dtype=np.uint64)[:, None])
    counters = draws * np.uint64(DRAW_STRIDE) + np.uint64(1)
    word = _splitmix_array(np.uint64(key % 2**64) + counters * np.uint64(_GOLDEN_GAMMA))
    layer = (word & np.uint64(127)).astype(np.intp)
    negative = ((word >> np.uint64(7)) & np.uint64(1)) == 1
    z = (word >> np.uint64(11)).astype(np.float64) * 2.0**-53 * ZIGGURAT_X[layer]
    out = np.where(negative, -z, z)
    for d, p in zip(*np.nonzero(z >= ZIGGURAT_X[layer + 1]), strict=True):
        out[d, p] = normal_draw(key, int(draws[d, p]))
    return out
