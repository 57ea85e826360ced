"""Compiled loops of the bound's recursion (:mod:`coopnav.bounds._pcrb`): the time update of
a covariance by a block-diagonal transition, in place."""

import numba
import numpy as np


@numba.njit(cache=True)
def block_congruence(cov, blocks):
    """``P <- F P F'`` in place, ``F`` block-diagonal with ``blocks`` ``(N, b, b)`` on the
    first ``N b`` states and the identity on the rest of ``cov`` ``(S, S)``."""
    n, b = blocks.shape[0], blocks.shape[1]
    size = cov.shape[0]
    tmp = np.empty(b)
    for i in range(n):
        first = i * b
        for k in range(size):
            for a in range(b):
                total = 0.0
                for c in range(b):
                    total += blocks[i, a, c] * cov[first + c, k]
                tmp[a] = total
            for a in range(b):
                cov[first + a, k] = tmp[a]
    for k in range(size):
        for j in range(n):
            first = j * b
            for a in range(b):
                total = 0.0
                for c in range(b):
                    total += cov[k, first + c] * blocks[j, a, c]
                tmp[a] = total
            for a in range(b):
                cov[k, first + a] = tmp[a]
