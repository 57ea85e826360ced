"""A gather micro-benchmark: the map reads of the weight kernel and nothing else.

The weight kernel reads the four grid nodes about every predicted UAV position. This loop
reads the same four nodes at node indices computed beforehand and sums them, so its rate is
what the machine's loads from the grid allow at the kernel's access pattern: an upper bound
of the kernel's rate, against which the arithmetic left in the kernel can be judged.
"""

import numba
import numpy as np
from numpy.typing import NDArray


def node_indices(px: NDArray[np.float64], py: NDArray[np.float64],
                 rel_xy: NDArray[np.float64], x0: float, y0: float, inv_dx: float,
                 inv_dy: float, nx: int) -> NDArray[np.int64]:
    """``(N, M)`` flat index of the lower-left grid node about each particle's predicted UAV
    ``j`` (gamma 0), UAV by UAV as the weight kernel visits them."""
    i = np.floor((px[None, :] + rel_xy[:, :1] - x0) * inv_dx).astype(np.int64)
    k = np.floor((py[None, :] + rel_xy[:, 1:] - y0) * inv_dy).astype(np.int64)
    return np.ascontiguousarray(k * nx + i)


@numba.njit(parallel=True, cache=True)
def gather_sum(flat, nodes, row, out):
    """``out[p] = sum_j`` of the four nodes about ``nodes[j, p]`` of the flat grid ``flat``
    (``row`` nodes per grid row), threads over particles."""
    n, m = nodes.shape
    for p in numba.prange(m):
        total = 0.0
        for j in range(n):
            node = nodes[j, p]
            total += flat[node] + flat[node + 1] + flat[node + row] + flat[node + row + 1]
        out[p] = total
