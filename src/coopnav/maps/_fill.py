"""Filling NaN holes in a grid."""

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage


def fill_holes(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fill NaN nodes: linear (Delaunay) inside the hull of the data, nearest node outside."""
    # Imported here: scipy.interpolate takes a third of a second to import, and only grids
    # with holes need it.
    from scipy import interpolate
    from scipy.spatial import QhullError

    holes = np.isnan(values)
    filled = values.copy()
    rows, cols = np.nonzero(~holes)
    hole_rows, hole_cols = np.nonzero(holes)
    if rows.size >= 3:
        try:
            filled[holes] = interpolate.griddata(
                (rows, cols), values[~holes], (hole_rows, hole_cols), method="linear"
            )
        except QhullError:  # collinear data: the nearest fill below covers it
            filled[holes] = np.nan
    still = np.isnan(filled)
    if still.any():
        _, (near_r, near_c) = ndimage.distance_transform_edt(
            np.isnan(values), return_distances=True, return_indices=True
        )
        filled[still] = values[near_r[still], near_c[still]]
    return filled
