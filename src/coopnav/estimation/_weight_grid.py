"""The map grid as the particle filter's weight kernels read it: rows padded to a power of two.

The weight kernels gather the four map nodes of every particle-UAV term at
``node = row * stride + column``. With a stride of ``2**shift`` that is a shift, not a 64-bit
vector multiply: the weight kernel on the bench's cloud (N = 16, 10,000 particles, the
default map's 1501 columns padded to 2048) ran in 130.7 us against 141.8 us, the same numbers
bit for bit. The padding is NaN and never read: a term reads columns up to ``columns - 1``.

A map's grid is laid out once per storage type and shared by every filter on the map (the 16
filters of a per-vehicle trial read one copy, in cache, not 16).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from coopnav.maps import MagneticMap

_GRIDS: weakref.WeakKeyDictionary[MagneticMap, dict[type[np.floating[Any]], WeightGrid]] = (
    weakref.WeakKeyDictionary())


@dataclass(frozen=True, eq=False)
class WeightGrid:
    """A map's grid for :func:`coopnav.estimation.kernels.log_likelihood` and its Student-t
    twin: ``values`` ``(ny, 2**shift)`` C-contiguous, of which the first ``columns`` columns are
    the map's (rows = y), then NaN; the first node and the inverse spacings as
    :class:`coopnav.maps.KernelGrid` has them."""

    values: NDArray[np.floating[Any]]
    columns: int
    shift: int
    x0_m: float
    y0_m: float
    inv_dx: float
    inv_dy: float

    def kernel_args(self) -> tuple[NDArray[np.floating[Any]], int, int, float, float, float,
                                   float]:
        """The kernels' grid arguments, in their order."""
        return (self.values, self.columns, self.shift, self.x0_m, self.y0_m, self.inv_dx,
                self.inv_dy)


def weight_grid(magnetic_map: MagneticMap,
                dtype: type[np.floating[Any]] = np.float64) -> WeightGrid:
    """``magnetic_map``'s grid laid out for the weight kernels in ``dtype`` storage (made once
    for each map and type, then shared)."""
    by_type = _GRIDS.setdefault(magnetic_map, {})
    key = np.dtype(dtype).type
    if key not in by_type:
        grid = magnetic_map.kernel_grid(dtype)
        rows, columns = grid.values.shape
        shift = max(int(columns - 1).bit_length(), 1)
        values = np.full((rows, 1 << shift), np.nan, dtype=grid.values.dtype)
        values[:, :columns] = grid.values
        values.flags.writeable = False
        by_type[key] = WeightGrid(values, columns, shift, grid.x0_m, grid.y0_m, grid.inv_dx,
                                  grid.inv_dy)
    return by_type[key]
