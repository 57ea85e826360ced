"""Compiled hot loops of the particle filter (numba, threads over particles).

The particle state is a structure of arrays: ``x``, ``y``, ``heading`` and ``gamma`` are
separate contiguous float64 arrays of length ``M``. Every particle is computed alone from its
own inputs, with no reduction across particles, so one seed gives bit-identical particles
whatever the number of threads. numba's own random functions inside a ``parallel=True`` loop
use per-thread generators and differ from run to run (docs/method.md section 4); the
propagation noise here is instead a counter-based stream: a 64-bit key drawn from the filter's
``numpy.random.Generator`` each step, and for particle ``p`` and draw ``d`` the SplitMix64
outputs of the counters of ``(p, d)`` (Steele, Lea and Flood, 2014, "Fast splittable
pseudorandom number generators", OOPSLA), turned into a normal by Marsaglia and Tsang's
ziggurat (2000, "The ziggurat method for generating random variables", J. Stat. Softw. 5(8)),
128 layers. A counter stream needs no state per thread, so it runs inside the threaded loop,
and the numbers do not depend on which thread computes which particle.
:mod:`coopnav.estimation.reference` holds the same steps, and the same stream, in plain
Python and NumPy.

The propagation works on blocks of particles in loops the compiler vectorizes: the
ziggurat's first try, which 97.2 % of draws accept (the mean of ``x_{i+1} / x_i``), for a
whole block, then the full draw for the rest; and sine and cosine by Cody and Waite's
reduction and Cephes' polynomials (Moshier, 1989, "Methods and programs for mathematical
functions", the library's ``sin.c``), within an ulp of the C library's (a call of which a
loop cannot vectorize).
"""

import math

import numba
import numpy as np

#: SplitMix64's increment (the golden ratio in 64 bits) and output mixing constants.
GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)
MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
MIX_2 = np.uint64(0x94D049BB133111EB)
#: 2**-53: a 53-bit integer times this is a double in [0, 1).
UNIT_53 = 2.0**-53
#: Counters reserved for each normal draw: a draw uses one uniform 97.2 % of the time, and
#: running out (some 30 rejections in a row) has a probability below 1e-50.
DRAW_STRIDE = 64
#: Particles per block of the weight loop: the UAV loop runs over a block's particles, which
#: stay in cache with their rotated offsets (about 40 kB a block).
BLOCK = 512


def ziggurat_tables(layers: int = 128, r: float = 3.442619855899,
                    v: float = 9.91256303526217e-3) -> tuple[np.ndarray, np.ndarray]:
    """Layer edges ``x_0 > x_1 = r > ... > x_layers = 0`` of the normal ziggurat, each layer
    of area ``v``, and ``f(x_i) = exp(-x_i^2 / 2)`` (Marsaglia and Tsang, 2000; ``r`` and
    ``v`` are their 128-layer constants). ``x_0 = v / f(r)`` is the base layer's width."""
    x = np.empty(layers + 1)
    x[0], x[1] = v / math.exp(-0.5 * r * r), r
    for i in range(2, layers):
        x[i] = math.sqrt(-2.0 * math.log(v / x[i - 1] + math.exp(-0.5 * x[i - 1] ** 2)))
    x[layers] = 0.0
    return x, np.exp(-0.5 * x * x)


ZIGGURAT_X, ZIGGURAT_F = ziggurat_tables()
ZIGGURAT_R = float(ZIGGURAT_X[1])

#: Cephes' ``exp`` (Moshier, 1989, the library's ``exp.c``): ``1 / ln 2``, ``ln 2`` in two
#: parts (the first of 21 bits) and the Pade coefficients of
#: ``exp(r) = 1 + 2 r P(r^2) / (Q(r^2) - r P(r^2))``, highest power first.
LOG2_E = 1.4426950408889634073599
LN2_HIGH = 6.93145751953125e-1
LN2_LOW = 1.42860682030941723212e-6
EXP_P = (1.26177193074810590878e-4, 3.02994407707441961300e-2, 9.99999999999999999910e-1)
EXP_Q = (3.00198505138664455042e-6, 2.52448340349684104192e-3, 2.27265548208155028766e-1,
         2.00000000000000000009e0)
#: ``2**-k`` for the wedge test's ``exp(-z^2 / 2)``, ``z < x_0 = 3.71``: ``k <= 10``.
POWERS_OF_HALF = 0.5 ** np.arange(11.0)
#: Relative margin of the vectorized wedge test: only a test this close is left to the
#: library's ``exp``.
SQUEEZE_MARGIN = 2.0**-40

#: pi / 2 in three parts (Cephes' ``DP1`` to ``DP3`` of pi / 4, doubled), the first two of 23
#: and 21 bits: ``n`` times them is exact for ``|n| < 2**30``.
PIO2_HIGH = 1.570796251296997070312
PIO2_MID = 7.549789415861596353360e-8
PIO2_LOW = 5.390302858158119052903e-15
#: Cephes' polynomials of ``sin(r) = r + r z S(z)`` and ``cos(r) = 1 - z / 2 + z^2 C(z)``,
#: ``z = r^2``, on ``|r| <= pi / 4``, highest power first.
SIN_COEFFS = (1.58962301576546568060e-10, -2.50507477628578072866e-8,
              2.75573136213857245213e-6, -1.98412698295895385996e-4,
              8.33333333332211858878e-3, -1.66666666666666307295e-1)
COS_COEFFS = (-1.13585365213876817300e-11, 2.08757008419747316778e-9,
              -2.75573141792967388112e-7, 2.48015872888517045348e-5,
              -1.38888888888730564116e-3, 4.16666666666665929218e-2)
#: Angles beyond this (rad) get ``math.sin`` and ``math.cos``: the reduction keeps its
#: accuracy up to about 2**30 (Cephes' ``lossth``).
SINCOS_LIMIT = 2.0**29


@numba.njit(inline="always", cache=True)
def mix64(z):
    """SplitMix64's output function of a 64-bit state."""
    z = (z ^ (z >> np.uint64(30))) * MIX_1
    z = (z ^ (z >> np.uint64(27))) * MIX_2
    return z ^ (z >> np.uint64(31))


@numba.njit(inline="always", cache=True)
def _bits(key, base, j):
    return mix64(key + (base + np.uint64(j + 1)) * GOLDEN_GAMMA)


@numba.njit(inline="always", cache=True)
def _open_unit(key, base, j):
    return (float(_bits(key, base, j) >> np.uint64(11)) + 0.5) * UNIT_53


@numba.njit(inline="always", cache=True)
def _ziggurat_try(bits):
    """One ziggurat try from 64 random bits: the layer (7 low bits, unsigned, so indexing
    adds no wraparound branch and loops of tries vectorize), the sign (bit 7), the abscissa
    (top 53 bits), and whether it falls inside the layer's rectangle (accepted at once)."""
    layer = bits & np.uint64(127)
    negative = (bits >> np.uint64(7)) & np.uint64(1) == np.uint64(1)
    z = float(bits >> np.uint64(11)) * UNIT_53 * ZIGGURAT_X[layer]
    return z, layer, negative, z < ZIGGURAT_X[layer + np.uint64(1)]


@numba.njit(inline="always", cache=True)
def normal_draw(key, draw):
    """Standard normal number ``draw`` of the stream ``key`` (ziggurat, 128 layers).

    Draw ``n`` uses the SplitMix64 states ``key + (64 n + j) G``, ``j = 1, 2, ...``: each
    try takes one (:func:`_ziggurat_try`); the rest serve the rare wedge and tail tests.
    """
    base = np.uint64(draw) * np.uint64(DRAW_STRIDE)
    j = 0
    z = 0.0
    negative = False
    while j < DRAW_STRIDE - 3:
        z, layer, negative, accepted = _ziggurat_try(_bits(key, base, j))
        j += 1
        if accepted:
            break
        if layer == np.uint64(0):
            # The tail beyond r (Marsaglia, 1964): r + a with a ~ Exp(r), accepted when
            # an Exp(1) draw exceeds a^2 / 2.
            a = -math.log(_open_unit(key, base, j)) / ZIGGURAT_R
            b = -math.log(_open_unit(key, base, j + 1))
            j += 2
            if 2.0 * b > a * a:
                z = ZIGGURAT_R + a
                break
            continue
        low = ZIGGURAT_F[layer]
        y = low + _open_unit(key, base, j) * (ZIGGURAT_F[layer + np.uint64(1)] - low)
        j += 1
        if y < math.exp(-0.5 * z * z):
            break
    return -z if negative else z


@numba.njit(inline="always", cache=True)
def exp_reduced(x):
    """Cephes' ``exp(x) = f 2**n`` (Moshier, 1989), without its under- and overflow checks:
    ``(f, n)``, ``f`` the Pade form on ``r = x - n ln 2``, ``|r| <= ln(2) / 2``, within two
    ulps. Branch-free, for loops the compiler vectorizes."""
    p0, p1, p2 = EXP_P
    q0, q1, q2, q3 = EXP_Q
    n = math.floor(x * LOG2_E + 0.5)
    r = (x - n * LN2_HIGH) - n * LN2_LOW
    rr = r * r
    p = r * ((p0 * rr + p1) * rr + p2)
    return 1.0 + 2.0 * p / ((((q0 * rr + q1) * rr + q2) * rr + q3) - p), n


@numba.njit(inline="always", cache=True)
def _exp_squeeze(x):
    """``exp(x)`` for ``-7 <= x <= 0`` within two ulps: :func:`exp_reduced`, the power of two
    from :data:`POWERS_OF_HALF`."""
    fraction, n = exp_reduced(x)
    return fraction * POWERS_OF_HALF[np.uint64(-n)]


@numba.njit(inline="always", cache=True)
def _wedge_or_second_try(key, base):
    """What :func:`normal_draw` returns for a draw whose first try failed the rectangle test,
    when it is decided by the wedge test or the second try; NaN otherwise (the tail, a second
    failed try, or a wedge test too close to call by :func:`_exp_squeeze`). Branch-free."""
    z, layer, negative, _ = _ziggurat_try(_bits(key, base, 0))
    low = ZIGGURAT_F[layer]
    y = low + _open_unit(key, base, 1) * (ZIGGURAT_F[layer + np.uint64(1)] - low)
    density = _exp_squeeze(-0.5 * z * z)
    # The squeeze's error is under 3 ulps of the library's exp, well within the margin, so a
    # decided test is the library's test.
    inside = y < density * (1.0 - SQUEEZE_MARGIN)
    outside = y > density * (1.0 + SQUEEZE_MARGIN)
    z2, _, negative2, accepted2 = _ziggurat_try(_bits(key, base, 2))
    first_value = -z if negative else z
    second_value = -z2 if negative2 else z2
    value = first_value if inside else (second_value if (outside and accepted2) else math.nan)
    return value if layer != np.uint64(0) else math.nan


@numba.njit(inline="always", cache=True)
def block_normals(key, first, rows, row, out):
    """Fill ``out`` ``(B,)`` with draw ``(first + q) rows + row`` of the stream ``key``, for
    ``q < B``: :func:`normal_draw`'s numbers, its first try vectorized."""
    # Draw (first + q) rows + row's first SplitMix64 state, key + (64 draw + 1) G, steps by
    # 64 rows G from one particle to the next: added, not multiplied out for each (a 64-bit
    # vector multiply is slow), the same numbers in 64-bit wrapping arithmetic.
    step = np.uint64(rows) * np.uint64(DRAW_STRIDE) * GOLDEN_GAMMA
    state = key + (np.uint64(first * rows + row) * np.uint64(DRAW_STRIDE)
                   + np.uint64(1)) * GOLDEN_GAMMA
    for q in range(out.size):
        z, _, negative, accepted = _ziggurat_try(mix64(state))
        state += step
        z = -z if negative else z
        # NaN marks a rejected first try, for the loops below.
        out[q] = z if accepted else math.nan
    # The rejected ones listed first: a scan with the full draw inlined in it ran slower.
    rejected = np.empty(out.size, dtype=np.int64)
    count = 0
    for q in range(out.size):
        if math.isnan(out[q]):
            rejected[count] = q
            count += 1
    # Their wedge tests and second tries, vectorized; NaN where the draw needs more.
    values = np.empty(count)
    for k in range(count):
        draw = np.uint64((first + rejected[k]) * rows + row)
        values[k] = _wedge_or_second_try(key, draw * np.uint64(DRAW_STRIDE))
    for k in range(count):
        q = rejected[k]
        out[q] = values[k] if not math.isnan(values[k]) else normal_draw(
            key, (first + q) * rows + row)


@numba.njit(inline="always", cache=True)
def _sin_cos(angle):
    n = math.floor(angle * (2.0 / math.pi) + 0.5)
    r = ((angle - n * PIO2_HIGH) - n * PIO2_MID) - n * PIO2_LOW
    z = r * r
    s0, s1, s2, s3, s4, s5 = SIN_COEFFS
    c0, c1, c2, c3, c4, c5 = COS_COEFFS
    sin_r = r + r * z * (((((s0 * z + s1) * z + s2) * z + s3) * z + s4) * z + s5)
    cos_r = 1.0 - 0.5 * z + z * z * (((((c0 * z + c1) * z + c2) * z + c3) * z + c4) * z + c5)
    # The quadrant n mod 4 (two's complement for n < 0): swap and negate.
    quadrant = np.int64(n) & 3
    odd = (quadrant & 1) == 1
    sin_a = cos_r if odd else sin_r
    cos_a = sin_r if odd else cos_r
    sin_a = -sin_a if (quadrant & 2) == 2 else sin_a
    cos_a = -cos_a if ((quadrant + 1) & 2) == 2 else cos_a
    return sin_a, cos_a


@numba.njit(inline="always", cache=True)
def block_sin_cos(angle, sin_out, cos_out):
    """Sine and cosine of ``angle`` ``(B,)`` into ``sin_out`` and ``cos_out``, within about an
    ulp (absolute error below 1e-15), vectorized for ``|angle| <=`` :data:`SINCOS_LIMIT`."""
    beyond = False
    for q in range(angle.size):
        sin_out[q], cos_out[q] = _sin_cos(angle[q])
        beyond |= abs(angle[q]) > SINCOS_LIMIT
    # Scanned only when needed: the test in the loop above is free, a scan of its own is not.
    if beyond:
        for q in range(angle.size):
            if abs(angle[q]) > SINCOS_LIMIT:
                sin_out[q] = math.sin(angle[q])
                cos_out[q] = math.cos(angle[q])


@numba.njit(parallel=True, cache=True)
def standard_normals(key, out):
    """Fill ``out`` ``(D, M)`` with the stream ``key``: row ``d`` of particle ``p`` is draw
    ``p D + d``, as :func:`propagate` uses it with ``D = 2K + 1``."""
    rows, m = out.shape
    for p in numba.prange(m):
        for d in range(rows):
            out[d, p] = normal_draw(key, p * rows + d)


@numba.njit(parallel=True, nogil=True, cache=True)
def log_likelihood(px, py, cos_gamma, sin_gamma, rel_xy, readings, inv_two_sigma2,
                   values, columns, shift, x0, y0, inv_dx, inv_dy, out):
    """Log-likelihood of the group's magnetic readings for every particle, into ``out``.

    ``out[p] = -sum_j (t_j - map(p_j))^2 * inv_two_sigma2[j]`` with UAV j predicted at
    ``p_j = (x_p, y_p) + Rot(gamma_p) r_j`` (Yang et al., 2020, section III.C, eqs. 15 and 18
    in the order of the paper's source), bilinear on the map, the Gaussian's constant dropped
    (it is the same for every particle).

    The particles are cut into blocks of :data:`BLOCK`; threads share the blocks, and within
    a block the UAV loop is outside and the particle loop inside, branch-free, so the
    compiler vectorizes it (gathering the four map nodes of each point).

    Parameters
    ----------
    px, py
        ``(M,)`` particle positions (m).
    cos_gamma, sin_gamma
        ``(M,)`` cosine and sine of each particle's group rotation (kept by
        :func:`propagate`).
    rel_xy
        ``(N, 2)`` position of each UAV relative to the filter's own (m), ``(0, 0)`` for itself.
    readings
        ``(N,)`` magnetometer readings (nT); a NaN reading is skipped.
    inv_two_sigma2
        ``(N,)`` ``1 / (2 sigma_j^2)`` of each reading's likelihood (1/nT^2).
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
    for b in numba.prange((m + BLOCK - 1) // BLOCK):
        start = b * BLOCK
        size = min(BLOCK, m - start)
        total = np.zeros(size)
        outside = np.zeros(size)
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
            weight = inv_two_sigma2[j]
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
                residual = reading - (bottom + ty * (top - bottom))
                total[q] -= residual * residual * weight
                outside[q] += 0.0 if inside else 1.0
        for q in range(size):
            # A NaN node (a hole in the map) makes the total NaN: -inf as well.
            value = total[q]
            out[start + q] = -math.inf if (outside[q] > 0.0 or math.isnan(value)) else value


@numba.njit(parallel=True, nogil=True, cache=True)
def log_likelihood_student_t(px, py, cos_gamma, sin_gamma, rel_xy, readings, inv_nu_sigma2,
                             half_nu_plus_one, values, columns, shift, x0, y0, inv_dx, inv_dy,
                             out):
    """:func:`log_likelihood` with a Student-t in place of each reading's Gaussian.

    ``out[p] = -(nu + 1) / 2 * sum_j log1p((t_j - map(p_j))^2 * inv_nu_sigma2[j])``, the
    t density of ``nu`` degrees of freedom and scale ``sigma_j`` less its constant: its heavy
    tails keep one outlying reading (or a patch of map error) from wiping out the particles
    that match the others (Lange, Little and Taylor, 1989, "Robust statistical modeling using
    the t distribution", JASA 84(408)). A separate kernel, so the Gaussian one keeps its
    vectorized loop; the same blocks, the same off-map rule.

    Parameters
    ----------
    inv_nu_sigma2
        ``(N,)`` ``1 / (nu sigma_j^2)`` of each reading (1/nT^2).
    half_nu_plus_one
        ``(nu + 1) / 2``.

    The other parameters are those of :func:`log_likelihood`.
    """
    m = px.size
    ny = values.shape[0]
    flat = values.ravel()
    u_max = columns - 1.0
    v_max = ny - 1.0
    last_i = np.uint64(columns - 2)
    last_k = np.uint64(ny - 2)
    row_shift = np.uint64(shift)
    row = np.uint64(1) << row_shift
    for b in numba.prange((m + BLOCK - 1) // BLOCK):
        start = b * BLOCK
        size = min(BLOCK, m - start)
        total = np.zeros(size)
        outside = np.zeros(size)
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
            rx_u = rel_xy[j, 0] * inv_dx
            ry_u = rel_xy[j, 1] * inv_dx
            rx_v = rel_xy[j, 0] * inv_dy
            ry_v = rel_xy[j, 1] * inv_dy
            weight = inv_nu_sigma2[j]
            for q in range(size):
                u = u0[q] + cos_g[q] * rx_u - sin_g[q] * ry_u
                v = v0[q] + sin_g[q] * rx_v + cos_g[q] * ry_v
                inside = (u >= 0.0) & (u <= u_max) & (v >= 0.0) & (v <= v_max)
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
                residual = reading - (bottom + ty * (top - bottom))
                total[q] -= math.log1p(residual * residual * weight)
                outside[q] += 0.0 if inside else 1.0
        for q in range(size):
            value = total[q] * half_nu_plus_one
            out[start + q] = -math.inf if (outside[q] > 0.0 or math.isnan(value)) else value


@numba.njit(parallel=True, nogil=True, cache=True)
def propagate(px, py, ph, pg, trig, speed, yaw_rate, dt, key, sigma_v, sigma_w, sigma_gamma,
              step_gamma):
    """Move every particle in place through ``K`` odometry samples, then step ``gamma``.

    Per sample ``k``, with the particle's own noisy odometry
    ``v = speed[k] + sigma_v n[2k]`` and ``w = yaw_rate[k] + sigma_w n[2k+1]``, the paper's
    model (Yang et al., 2020, section III.C, eq. 13, the EKF's eq. 6 per particle)::

        th += dt w;  x += dt v cos(th);  y += dt v sin(th)

    and after the ``K`` samples, if ``step_gamma``, the random walk
    ``gamma += sigma_gamma n[2K]``. The draws ``n`` of particle ``p`` are column ``p`` of
    :func:`standard_normals` with ``D = 2K + 1`` rows.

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
    """
    m = px.size
    n_samples = speed.size
    rows = 2 * n_samples + 1
    for b in numba.prange((m + BLOCK - 1) // BLOCK):
        start = b * BLOCK
        size = min(BLOCK, m - start)
        # Block-local arrays, as in log_likelihood: loops over them vectorize.
        x = px[start:start + size].copy()
        y = py[start:start + size].copy()
        angle = ph[start:start + size].copy()
        sin_a = np.empty(size)
        cos_a = np.empty(size)
        noise_v = np.empty(size)
        noise_w = np.empty(size)
        for k in range(n_samples):
            block_normals(key, start, rows, 2 * k, noise_v)
            block_normals(key, start, rows, 2 * k + 1, noise_w)
            for q in range(size):
                angle[q] += dt * (yaw_rate[k] + sigma_w * noise_w[q])
            block_sin_cos(angle, sin_a, cos_a)
            for q in range(size):
                step = dt * (speed[k] + sigma_v * noise_v[q])
                x[q] += step * cos_a[q]
                y[q] += step * sin_a[q]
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

