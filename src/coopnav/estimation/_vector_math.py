"""Vectorizable numerics behind the particle filter's kernels: counter-based normal draws and
Cephes' ``exp``, ``sin`` and ``cos`` (numba).

These are speed and reproducibility devices, not part of the model
(:mod:`coopnav.estimation.kernels` holds the model's loops). numba's own random functions
inside a ``parallel=True`` loop use per-thread generators and differ from run to run; the
propagation noise is instead a counter-based stream: a 64-bit key drawn from the filter's
``numpy.random.Generator`` each step, and for particle ``p`` and draw ``d`` the SplitMix64
outputs of the counters of ``(p, d)`` (Steele, Lea and Flood, 2014, "Fast splittable
pseudorandom number generators", OOPSLA), turned into a normal by Marsaglia and Tsang's
ziggurat (2000, "The ziggurat method for generating random variables", J. Stat. Softw. 5(8)),
128 layers. A counter stream needs no state per thread, so it runs inside the threaded loop,
and the numbers do not depend on which thread computes which particle.
:mod:`coopnav.estimation.reference` draws the same stream in NumPy.

Blocks of draws run in loops the compiler vectorizes: the ziggurat's first try, which 97.2 %
of draws accept (the mean of ``x_{i+1} / x_i``), for a whole block, then the full scalar draw
for the rest; and sine and cosine by Cody and Waite's reduction and Cephes' polynomials (Moshier,
1989, "Methods and programs for mathematical functions", the library's ``sin.c``), within an
ulp of the C library's (a call of which a loop cannot vectorize).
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
        # NaN marks a rejected first try, for the full draw below.
        out[q] = z if accepted else math.nan
    for q in range(out.size):
        if math.isnan(out[q]):
            out[q] = normal_draw(key, (first + q) * rows + row)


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
    ``p D + d``, as :func:`coopnav.estimation.kernels.propagate` uses it with
    ``D = 2K + 1``."""
    rows, m = out.shape
    for p in numba.prange(m):
        for d in range(rows):
            out[d, p] = normal_draw(key, p * rows + d)
