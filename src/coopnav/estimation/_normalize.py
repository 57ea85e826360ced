"""A filter update's weights in one compiled call: normalization, ESS and the weighted means.

NumPy's version (the sum with the prior, the maximum, ``exp``, two sums, two divisions, then
a matrix-vector product for the estimate) makes eight passes over the particles and as many
calls. Here the
particles are cut into fixed blocks that threads share; each block's sums are kept apart and
added in block order, and within a block every sum is taken in one fixed order
(:func:`fold_sum`), so the result depends neither on the number of threads nor on the CPU's
vector width: a parent process and its workers may compile for different widths (numba
fixes its target when it is first imported, which may be before coopnav sets it).

``exp`` is Cephes' (Moshier, 1989, "Methods and programs for mathematical functions", the
library's ``exp.c``): a Pade form on ``|r| <= ln(2) / 2`` and the power of two built from its
bits, in a loop the compiler vectorizes (a call of the C library's cannot be); a weight below
``exp(MIN_LOG)`` of the largest is 0. The functions use numba's NumPy error model: its Python
one checks every division for a zero divisor, and the branch keeps loops from vectorizing.
Loops index block views from 0, so numba adds no negative-index wraparound to them either.
"""

import math

import numba
import numpy as np

# Cephes' ``exp``, which the propagation's wedge tests use too.
from coopnav.estimation._vector_math import exp_reduced

# The kernels' blocks (a power of two, for add_block_max): numba's static schedule then gives
# a thread the particles it has just moved and weighed, still in its core's cache.
from coopnav.estimation.kernels import BLOCK

#: Cephes' ``MINLOG = ln(2**-1022)``, below which ``exp`` is taken as 0.
MIN_LOG = -7.08396418532264106224e2
#: Lanes of :func:`fold_sum`'s partial sums (a power of two dividing :data:`BLOCK`).
FOLD = 64
#: The IEEE double's exponent bias and the position of its exponent bits.
EXPONENT_BIAS = 1023
MANTISSA_BITS = 52


@numba.njit(error_model="numpy", cache=True)
def add_block_max(values, increments):
    """Add ``increments`` to ``values`` (at most :data:`BLOCK` long) and return the largest
    sum, NaN if one is NaN, ``-inf`` if there are none: halving, each step a loop the
    compiler vectorizes."""
    terms = np.full(BLOCK, -math.inf)
    for q in range(values.size):
        values[q] += increments[q]
        terms[q] = values[q]
    half = BLOCK // 2
    while half > 0:
        for q in range(half):
            a = terms[q]
            b = terms[q + half]
            terms[q] = a if (a > b or a != a) else b
        half //= 2
    return terms[0]


@numba.njit(error_model="numpy", cache=True)
def block_exp(log_w, peak, out):
    """``exp(log_w - peak)`` into ``out``, for ``log_w <= peak``; within two ulps of the C
    library's, 0 below :data:`MIN_LOG`."""
    powers = np.empty(log_w.size, dtype=np.int64)
    for q in range(log_w.size):
        value = log_w[q] - peak
        low = value < MIN_LOG
        fraction, n = exp_reduced(0.0 if low else value)
        out[q] = 0.0 if low else fraction
        powers[q] = (np.int64(n) + EXPONENT_BIAS) << MANTISSA_BITS
    scale = powers.view(np.float64)
    for q in range(log_w.size):
        out[q] *= scale[q]


@numba.njit(error_model="numpy", cache=True)
def fold_sum(terms, size, partial):
    """Sum of ``terms[:size]`` (``terms`` :data:`BLOCK` long, overwritten) in a fixed order:
    the chunks of :data:`FOLD` added lane by lane into ``partial``, one chunk after the other,
    then the lanes added pairwise. No loop carries a sum from one step to the next, so the
    compiler vectorizes them all, and the result is the same at any vector width."""
    terms[size:] = 0.0
    partial[:] = terms[:FOLD]
    for c in range(1, BLOCK // FOLD):
        chunk = terms[c * FOLD:(c + 1) * FOLD]
        for lane in range(FOLD):
            partial[lane] += chunk[lane]
    half = FOLD // 2
    while half > 0:
        for lane in range(half):
            partial[lane] += partial[lane + half]
        half //= 2
    return partial[0]


@numba.njit(error_model="numpy", cache=True)
def block_sums(w, state, start, out):
    """``out = [sum w, sum w^2, sum w state[0, start:], ...]`` over the block ``w``, each
    by :func:`fold_sum`."""
    size = w.size
    terms = np.empty(BLOCK)
    partial = np.empty(FOLD)
    for q in range(size):
        terms[q] = w[q]
    out[0] = fold_sum(terms, size, partial)
    for q in range(size):
        terms[q] = w[q] * w[q]
    out[1] = fold_sum(terms, size, partial)
    for r in range(state.shape[0]):
        row = state[r, start:start + size]
        for q in range(size):
            terms[q] = w[q] * row[q]
        out[2 + r] = fold_sum(terms, size, partial)


@numba.njit(parallel=True, nogil=True, error_model="numpy", cache=True)
def normalize_in_place(log_prior, log_w, weights, state, means):
    """Add the prior log-weights to the update's and normalize the sum in place; return
    ``(log_normalizer, ess)``.

    Parameters
    ----------
    log_prior
        ``(M,)`` log-weights before the update.
    log_w
        ``(M,)`` the update's log-likelihoods, ``-inf`` for weight zero; after the call, the
        new log-weights: ``log`` of the weights when the log normalizer is finite, else the
        sum unnormalized.
    weights
        ``(M,)`` output: the normalized weights when the log normalizer is finite,
        undefined otherwise.
    state
        ``(R, M)`` particle state, one row per component.
    means
        ``(R,)`` output: the weighted mean of each row of ``state`` when the log normalizer
        is finite, undefined otherwise.

    Returns
    -------
    log_normalizer
        ``log(sum(exp(log_prior + log_w)))``: ``-inf`` when no log-weight is finite, NaN when one is
        NaN, ``+inf`` when one is.
    ess
        Kish's effective sample size ``(sum w)^2 / sum w^2``; 0 when the log normalizer is
        not finite.
    """
    m = log_w.size
    rows = state.shape[0]
    blocks = (m + BLOCK - 1) // BLOCK
    peaks = np.empty(blocks)
    for b in numba.prange(blocks):
        peaks[b] = add_block_max(log_w[b * BLOCK:(b + 1) * BLOCK],
                                 log_prior[b * BLOCK:(b + 1) * BLOCK])
    peak = -math.inf
    for b in range(blocks):
        peak = peaks[b] if (peaks[b] > peak or peaks[b] != peaks[b]) else peak
    if not math.isfinite(peak):
        return peak, 0.0
    sums = np.empty((blocks, 2 + rows))
    for b in numba.prange(blocks):
        start = b * BLOCK
        block_w = weights[start:start + BLOCK]
        block_exp(log_w[start:start + BLOCK], peak, block_w)
        block_sums(block_w, state, start, sums[b])
    totals = np.zeros(2 + rows)
    for b in range(blocks):
        for c in range(2 + rows):
            totals[c] += sums[b, c]
    total = totals[0]
    log_normalizer = peak + math.log(total)
    scale = 1.0 / total
    for b in numba.prange(blocks):
        block_w = weights[b * BLOCK:(b + 1) * BLOCK]
        block_log_w = log_w[b * BLOCK:(b + 1) * BLOCK]
        for q in range(block_w.size):
            block_w[q] *= scale
            block_log_w[q] -= log_normalizer
    for r in range(rows):
        means[r] = totals[2 + r] * scale
    return log_normalizer, total * total / totals[1]
