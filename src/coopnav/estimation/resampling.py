"""Resampling schemes, effective sample size and log-weight normalization.

The schemes are plain functions with one signature, ``scheme(weights, rng) -> indices``, so a
filter swaps them by name (:data:`RESAMPLERS`), as in N. Chopin's ``particles`` library. Each
returns ``M`` ancestor indices for ``M`` normalized weights and is unbiased: the expected
number of copies of particle ``i`` is ``M w_i``. They differ in variance (Douc, Cappe and
Moulines, 2005, "Comparison of resampling schemes for particle filtering", ISPA):
multinomial > residual, stratified > systematic in practice.

Rounding never yields an index out of range or a zero-weight ancestor: the cumulative sum is
divided by its total and set to exactly 1 from the last positive weight on, and the uniforms
are kept below 1.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Indices = NDArray[np.intp]
Resampler = Callable[[NDArray[np.float64], np.random.Generator], Indices]

#: The largest double below 1: uniforms are clamped to it, since ``(U + M - 1) / M`` rounds to
#: exactly 1 for large ``M`` and ``U`` close to 1.
_BELOW_ONE = float(np.nextafter(1.0, 0.0))


def normalize_log_weights(
    log_weights: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float]:
    """Normalized weights and the log of their sum, by log-sum-exp.

    Parameters
    ----------
    log_weights
        ``(M,)`` unnormalized log-weights; ``-inf`` and NaN both mean weight zero.

    Returns
    -------
    weights
        ``(M,)`` weights summing to 1. Uniform when no log-weight is finite.
    log_normalizer
        ``log(sum(exp(log_weights)))``, ``-inf`` when no log-weight is finite (the caller's
        sign that the weights carry no information).
    """
    log_w = np.where(np.isnan(log_weights), -np.inf, log_weights)
    peak = float(np.max(log_w)) if log_w.size else -np.inf
    if not np.isfinite(peak):
        return np.full(log_w.size, 1.0 / max(log_w.size, 1)), -np.inf
    weights = np.exp(log_w - peak)
    total = float(weights.sum())
    weights /= total
    return weights, peak + float(np.log(total))


def effective_sample_size(weights: NDArray[np.float64]) -> float:
    """Kish's effective sample size ``(sum w)^2 / sum w^2``: ``M`` if uniform, 1 if one-hot."""
    w = np.asarray(weights, dtype=np.float64)
    return float(w.sum() ** 2 / np.dot(w, w))


def systematic(weights: NDArray[np.float64], rng: np.random.Generator) -> Indices:
    """Systematic resampling: one uniform ``U``, points ``(U + i) / M``, ``i = 0..M-1``.

    Every particle gets ``floor(M w_i)`` or ``ceil(M w_i)`` copies.
    """
    cdf = _cumulative(weights)
    return _search(cdf, (rng.random() + np.arange(cdf.size)) / cdf.size)


def stratified(weights: NDArray[np.float64], rng: np.random.Generator) -> Indices:
    """Stratified resampling: one uniform in each stratum ``[i / M, (i + 1) / M)``."""
    cdf = _cumulative(weights)
    return _search(cdf, (np.arange(cdf.size) + rng.random(cdf.size)) / cdf.size)


def multinomial(weights: NDArray[np.float64], rng: np.random.Generator) -> Indices:
    """Multinomial resampling: ``M`` independent draws from the weights."""
    cdf = _cumulative(weights)
    return _search(cdf, rng.random(cdf.size))


def residual(weights: NDArray[np.float64], rng: np.random.Generator) -> Indices:
    """Residual resampling: ``floor(M w_i)`` copies each, the rest drawn multinomially.

    The remaining ``R = M - sum floor(M w_i)`` ancestors are drawn from the residual weights
    ``M w_i - floor(M w_i)`` (Liu and Chen, 1998, JASA 93(443)).
    """
    w = _checked(weights)
    m = w.size
    scaled = m * (w / w.sum())
    copies = np.floor(scaled).astype(np.intp)
    deterministic = np.repeat(np.arange(m), copies)
    remaining = m - deterministic.size
    if remaining == 0:
        return deterministic
    left = scaled - copies
    # Rounding can leave R > 0 with every residual zero; then draw from the weights themselves.
    left_cdf = _cumulative(left if left.sum() > 0 else w)
    return np.concatenate([deterministic, _search(left_cdf, rng.random(remaining))])


RESAMPLERS: dict[str, Resampler] = {
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
    "multinomial": multinomial,
}


def _checked(weights: NDArray[np.float64]) -> NDArray[np.float64]:
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not w.sum() > 0:
        raise ValueError("weights must be finite, non-negative and not all zero")
    return w


def _cumulative(weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cumulative weights divided by their total, exactly 1 from the last positive weight."""
    w = _checked(weights)
    cdf = np.cumsum(w)
    cdf /= cdf[-1]
    cdf[np.flatnonzero(w)[-1]:] = 1.0
    return cdf


def _search(cdf: NDArray[np.float64], uniforms: NDArray[np.float64]) -> Indices:
    """Index ``i`` with ``cdf[i-1] <= u < cdf[i]`` for each uniform ``u`` (a positive weight)."""
    u = np.minimum(uniforms, _BELOW_ONE)
    return np.searchsorted(cdf, u, side="right").astype(np.intp, copy=False)
