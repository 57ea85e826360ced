"""The particle filter's two loops, compiled (numba, threads over particles): the propagation
(eq. 13) and the weights (eq. 18, or another likelihood of
:mod:`coopnav.estimation.likelihoods`).

The particle state is a set of rows of one array (:mod:`coopnav.estimation.state`); the
kernels take the rows they need as separate contiguous float64 arrays of length ``M``.
Every particle is computed alone from its own inputs, with no reduction across particles, so
one seed gives bit-identical particles whatever the number of threads. The particles are cut
into blocks of :data:`BLOCK` that threads share, and within a block the loops run
branch-free over the block's particles, so the compiler vectorizes them. The vectorizable
normal draws and sines they use are :mod:`coopnav.estimation._vector_math`;
:mod:`coopnav.estimation.reference` holds the same two loops in NumPy.
"""

import math

import numba
import numpy as np

from coopnav.estimation._vector_math import block_normals, block_sin_cos
from coopnav.estimation.likelihoods import residual_cost, residual_influence
from coopnav.estimation.motion import moved, turned

#: Particles per block of the loops: the UAV loop runs over a block's particles, which stay
#: in cache with their rotated offsets (about 40 kB a block).
BLOCK = 512
#: 1 / sqrt(2): a standard normal ``n`` is uniform as ``erfc(-n / sqrt(2)) / 2``.
SQRT_HALF = math.sqrt(0.5)


@numba.njit(parallel=True, nogil=True, cache=True)
def log_likelihood(likelihood, scale, px, py, cos_gamma, sin_gamma, rel_xy, readings, factors,
                   offsets, offset_states, gains, offsets_out, values, columns, shift, x0, y0,
                   inv_dx, inv_dy, out):
    """Log-likelihood of the group's magnetic readings for every particle, into ``out``.

    ``out[p] = -scale * sum_j cost(t_j - map(p_j) - b_pj, factors[j])`` with UAV j predicted at
    ``p_j = (x_p, y_p) + Rot(gamma_p) r_j`` (Yang et al., 2020, section III.C, eqs. 15 and 18
    in the order of the paper's source), bilinear on the map, the likelihood's constant
    dropped (it is the same for every particle). ``cost`` is the residual term of the
    likelihood whose parameter record ``likelihood`` is (:mod:`coopnav.estimation.likelihoods`),
    inlined into the loop: one compiled kernel per likelihood.

    ``b_pj`` is the particle's estimate of reading j's magnetic offset
    (:mod:`coopnav.estimation.offsets`), the sum of its offset means ``offset_states[j]``,
    taken after readings ``0..j-1``: each reading's innovation ``e`` moves the particle's
    means by ``gains[j] influence(e)`` (the shared Kalman gain; the likelihood's influence
    is ``e`` for the Gaussian, the Kalman update). The means after every reading go to
    ``offsets_out``. Without offset states (``S = 0``) ``b_pj = 0`` and the loops over them
    are empty: eq. 18 as it is.

    Within a block of particles the UAV loop is outside and the particle loop inside,
    branch-free, so the compiler vectorizes it (gathering the four map nodes of each point).

    Parameters
    ----------
    likelihood
        The likelihood's parameter record (:attr:`Likelihood.parameters
        <coopnav.estimation.likelihoods.Likelihood.parameters>`).
    scale
        The likelihood's ``scale``.
    px, py
        ``(M,)`` particle positions (m).
    cos_gamma, sin_gamma
        ``(M,)`` cosine and sine of each particle's group rotation (kept by
        :func:`propagate`).
    rel_xy
        ``(N, 2)`` position of each UAV relative to the filter's own (m), ``(0, 0)`` for itself.
    readings
        ``(N,)`` magnetometer readings (nT); a NaN reading is skipped.
    factors
        ``(N,)`` each reading's ``factor`` of the likelihood.
    offsets
        ``(S, M)`` each particle's offset means before the readings (``S`` may be 0).
    offset_states
        ``(N, parts)`` int64: the offset states whose sum is each reading's offset.
    gains
        ``(N, S)`` the Kalman gain of each reading
        (:func:`coopnav.estimation.offsets.sequential_gains`).
    offsets_out
        ``(S, M)`` output: the offset means after the readings.
    values, columns, shift, x0, y0, inv_dx, inv_dy
        The map grid as :func:`coopnav.estimation._weight_grid.weight_grid` lays it out
        (:meth:`~coopnav.estimation._weight_grid.WeightGrid.kernel_args`): ``(ny, 2**shift)``
        values, float64 or float32, of which the first ``columns`` are the map's columns.
    out
        ``(M,)`` output; ``-inf`` for a particle that puts any used UAV off the map (or on a
        NaN hole of it).
    """
    m = px.size
    ny = values.shape[0]
    flat = values.ravel()
    u_max = columns - 1.0
    v_max = ny - 1.0
    # Unsigned node indices: numba then adds no negative-index wraparound, whose branch
    # would keep the loop from vectorizing.
    last_i = np.uint64(columns - 2)
    last_k = np.uint64(ny - 2)
    # Rows 2**shift apart: the node's row offset is a shift, not a vector multiply.
    row_shift = np.uint64(shift)
    row = np.uint64(1) << row_shift
    n_offsets = offsets.shape[0]
    parts = offset_states.shape[1]
    for b in numba.prange((m + BLOCK - 1) // BLOCK):
        start = b * BLOCK
        size = min(BLOCK, m - start)
        total = np.zeros(size)
        outside = np.zeros(size)
        b_hat = offsets[:, start:start + size].copy()
        offset = np.zeros(size)
        innovation = np.empty(size)
        # Block-local copies: the compiler then knows they alias nothing and vectorizes the
        # loop below (views of the inputs made it two and a half times slower).
        cos_g = np.empty(size)
        sin_g = np.empty(size)
        u0 = np.empty(size)
        v0 = np.empty(size)
        for q in range(size):
            cos_g[q] = cos_gamma[start + q]
            sin_g[q] = sin_gamma[start + q]
            u0[q] = (px[start + q] - x0) * inv_dx
            v0[q] = (py[start + q] - y0) * inv_dy
        for j in range(readings.size):
            reading = readings[j]
            if math.isnan(reading):
                continue
            # The rotated offset, in grid cells: u = u0 + (cos rx - sin ry) / dx, and so on.
            rx_u = rel_xy[j, 0] * inv_dx
            ry_u = rel_xy[j, 1] * inv_dx
            rx_v = rel_xy[j, 0] * inv_dy
            ry_v = rel_xy[j, 1] * inv_dy
            factor = factors[j]
            offset[:] = 0.0
            for part in range(parts):
                state = offset_states[j, part]
                for q in range(size):
                    offset[q] += b_hat[state, q]
            for q in range(size):
                u = u0[q] + cos_g[q] * rx_u - sin_g[q] * ry_u
                v = v0[q] + sin_g[q] * rx_v + cos_g[q] * ry_v
                inside = (u >= 0.0) & (u <= u_max) & (v >= 0.0) & (v <= v_max)
                # Off the map (or NaN) reads node (0, 0) and is counted in ``outside``.
                u = u if inside else 0.0
                v = v if inside else 0.0
                i = min(np.uint64(u), last_i)
                k = min(np.uint64(v), last_k)
                tx = u - float(i)
                ty = v - float(k)
                node = (k << row_shift) + i
                v00 = flat[node]
                v01 = flat[node + np.uint64(1)]
                v10 = flat[node + row]
                v11 = flat[node + row + np.uint64(1)]
                bottom = v00 + tx * (v01 - v00)
                top = v10 + tx * (v11 - v10)
                residual = reading - (bottom + ty * (top - bottom)) - offset[q]
                total[q] -= residual_cost(likelihood, residual, factor)
                outside[q] += 0.0 if inside else 1.0
                # Off the map or on a hole the particle's weight is 0: its means stay finite.
                innovation[q] = residual if (inside and residual == residual) else 0.0
            if n_offsets > 0:
                # What the innovation moves the offsets by (influence(0) = 0).
                for q in range(size):
                    innovation[q] = residual_influence(likelihood, innovation[q], factor)
            for state in range(n_offsets):
                gain = gains[j, state]
                for q in range(size):
                    b_hat[state, q] += gain * innovation[q]
        offsets_out[:, start:start + size] = b_hat
        for q in range(size):
            # A NaN node (a hole in the map) makes the total NaN: -inf as well.
            value = total[q] * scale
            out[start + q] = -math.inf if (outside[q] > 0.0 or math.isnan(value)) else value


@numba.njit(parallel=True, nogil=True, cache=True)
def propagate(px, py, ph, pg, trig, speed, yaw_rate, dt, key, sigma_v, sigma_w, sigma_gamma,
              step_gamma, bias_v, bias_w, walk_v, walk_w, step_biases, wide, wide_factor,
              enter, leave, step_regimes):
    """Switch every particle's process-noise regime, move it in place through ``K`` odometry
    samples, then step ``gamma`` and the odometry biases.

    If ``step_regimes``, a particle first switches regime: from the one noise to the wide one
    when ``u < enter``, back when ``u < leave``, ``u = Phi(n[D-1])`` uniform. Per sample
    ``k``, with the particle's own noisy odometry less its biases
    ``v = speed[k] - b_v + f sigma_v n[2k]`` and ``w = yaw_rate[k] - b_w + f sigma_w n[2k+1]``
    (``f`` is 1, or ``wide_factor`` for a particle in the wide regime), the paper's model
    (Yang et al., 2020, section III.C, eq. 13: the EKF's eq. 6 per particle,
    :func:`coopnav.estimation.motion.turned` and :func:`~coopnav.estimation.motion.moved`)::

        th += dt w;  x += dt v cos(th);  y += dt v sin(th)

    and after the ``K`` samples, if ``step_gamma``, the random walk
    ``gamma += sigma_gamma n[2K]``; if ``step_biases``, the biases' random walks
    ``b_v += walk_v n[2K+1]``, ``b_w += walk_w n[2K+2]``. The draws ``n`` of particle ``p``
    are column ``p`` of :func:`coopnav.estimation._vector_math.standard_normals` with
    ``D = 2K + 1`` rows, two more with the biases and one more with the regimes.

    Parameters
    ----------
    px, py, ph, pg
        ``(M,)`` particle x, y (m), heading and gamma (rad), updated in place.
    trig
        ``(4, M)`` cos and sin of the heading, cos and sin of gamma, updated to the new
        values (the heading's come free with the motion; the weights and the circular means
        reuse them all).
    speed, yaw_rate
        ``(K,)`` measured speed (m/s) and yaw rate (rad/s), in time order.
    dt
        Time of one odometry sample (s).
    key
        ``uint64`` key of this call's noise stream.
    sigma_v, sigma_w, sigma_gamma
        Noise sigmas: speed (m/s), yaw rate (rad/s), gamma per call (rad).
    step_gamma
        Whether to step gamma (False for a filter without it).
    bias_v, bias_w
        ``(M,)`` each particle's speed (m/s) and yaw-rate (rad/s) bias, updated in place; all
        zero for a filter that does not estimate them.
    walk_v, walk_w
        The biases' random-walk sigmas per call (m/s, rad/s).
    step_biases
        Whether to step the biases (False for a filter without them).
    wide
        ``(M,)`` each particle's regime, 1.0 for the wide noise and 0.0 for the one noise,
        updated in place; all zero for a filter with one noise.
    wide_factor
        The wide noise over the one noise.
    enter, leave
        This call's probabilities of switching to the wide noise and back.
    step_regimes
        Whether to switch the regimes (False for a filter with one noise).
    """
    m = px.size
    n_samples = speed.size
    rows = 2 * n_samples + 1 + (2 if step_biases else 0) + (1 if step_regimes else 0)
    for b in numba.prange((m + BLOCK - 1) // BLOCK):
        start = b * BLOCK
        size = min(BLOCK, m - start)
        # Block-local arrays, as in log_likelihood: loops over them vectorize.
        x = px[start:start + size].copy()
        y = py[start:start + size].copy()
        angle = ph[start:start + size].copy()
        b_v = bias_v[start:start + size].copy()
        b_w = bias_w[start:start + size].copy()
        sin_a = np.empty(size)
        cos_a = np.empty(size)
        noise_v = np.empty(size)
        noise_w = np.empty(size)
        s_v = np.full(size, sigma_v)
        s_w = np.full(size, sigma_w)
        if step_regimes:
            block_normals(key, start, rows, rows - 1, noise_v)
            for q in range(size):
                u = 0.5 * math.erfc(-noise_v[q] * SQRT_HALF)
                was_wide = wide[start + q] > 0.5
                now_wide = (u >= leave) if was_wide else (u < enter)
                wide[start + q] = 1.0 if now_wide else 0.0
                f = wide_factor if now_wide else 1.0
                s_v[q] = sigma_v * f
                s_w[q] = sigma_w * f
        for k in range(n_samples):
            block_normals(key, start, rows, 2 * k, noise_v)
            block_normals(key, start, rows, 2 * k + 1, noise_w)
            for q in range(size):
                angle[q] = turned(angle[q], yaw_rate[k] - b_w[q] + s_w[q] * noise_w[q], dt)
            block_sin_cos(angle, sin_a, cos_a)
            for q in range(size):
                x[q], y[q] = moved(x[q], y[q], speed[k] - b_v[q] + s_v[q] * noise_v[q], dt,
                                   cos_a[q], sin_a[q])
        px[start:start + size] = x
        py[start:start + size] = y
        ph[start:start + size] = angle
        if n_samples > 0:
            trig[0, start:start + size] = cos_a
            trig[1, start:start + size] = sin_a
        if step_gamma:
            block_normals(key, start, rows, 2 * n_samples, noise_v)
            for q in range(size):
                angle[q] = pg[start + q] + sigma_gamma * noise_v[q]
            block_sin_cos(angle, sin_a, cos_a)
            pg[start:start + size] = angle
            trig[2, start:start + size] = cos_a
            trig[3, start:start + size] = sin_a
        if step_biases:
            block_normals(key, start, rows, 2 * n_samples + 1, noise_v)
            block_normals(key, start, rows, 2 * n_samples + 2, noise_w)
            for q in range(size):
                bias_v[start + q] = b_v[q] + walk_v * noise_v[q]
                bias_w[start + q] = b_w[q] + walk_w * noise_w[q]
