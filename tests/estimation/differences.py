"""Finite differences for the estimator tests' Jacobian checks."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def central_difference(f, x0: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """Jacobian of ``f`` at ``x0`` by central differences, ``(f.size, x0.size)``."""
    columns = []
    for k in range(x0.size):
        dx = np.zeros_like(x0)
        dx[k] = step
        columns.append((np.ravel(f(x0 + dx)) - np.ravel(f(x0 - dx))) / (2 * step))
    return np.column_stack(columns)
