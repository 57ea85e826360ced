"""MagNav.jl map files: HDF5, the CSV folder, and MATLAB ``.mat`` (v5 and v7.3).

All three hold ``map`` (nT, one row per ``yy`` value as MagNav sees it), the node vectors
``xx`` and ``yy``, the altitude ``alt`` and optionally ``mask`` (true or 1 where the map holds
data), either at the top level or inside one struct (group), as MagNav's ``map_data``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coopnav.errors import MapFileError
from coopnav.maps._read_common import altitude_from
from coopnav.maps._source import SourceGrid

FIELDS = ("map", "xx", "yy", "alt", "mask")
_REQUIRED = ("map", "xx", "yy")
#: Coordinates beyond this magnitude cannot be angles: metres.
METRIC_ABOVE = 1000.0
#: Node steps below this, with every coordinate inside radian ranges, are radians (MagNav.jl's
#: own unit): 5e-4 rad is about 3 km, a coarse grid, while 5e-4 degrees is only 55 m.
RADIAN_STEP_BELOW = 5e-4


def node_units(
    xx: NDArray[np.float64], yy: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool, str]:
    """Decide the unit of MagNav node vectors, the file never saying it.

    The rule: if any |value| exceeds 1000, or the values fit no angle range (|yy| > 90 or
    |xx| > 360), metres; else if max|xx| > 2 pi or max|yy| > pi/2, degrees; else if the node
    step (the larger of the two) is below 5e-4, radians (MagNav.jl's unit), converted to
    degrees; otherwise degrees.

    Returns
    -------
    x, y
        The nodes, in metres or degrees.
    geographic
        Whether they are longitude/latitude.
    unit
        The unit found: ``"m"``, ``"deg"`` or ``"rad"``.
    """
    ax, ay = float(np.abs(xx).max()), float(np.abs(yy).max())
    if max(ax, ay) > METRIC_ABOVE or ay > 90 or ax > 360:
        return xx, yy, False, "m"
    if ax > 2 * math.pi or ay > math.pi / 2:
        return xx, yy, True, "deg"
    step = max(np.ptp(xx) / max(xx.size - 1, 1), np.ptp(yy) / max(yy.size - 1, 1))
    if step < RADIAN_STEP_BELOW:
        return np.degrees(xx), np.degrees(yy), True, "rad"
    return xx, yy, True, "deg"


def read_magnav_h5(path: Path) -> SourceGrid:
    """A MagNav.jl HDF5 map: datasets ``map``, ``xx``, ``yy``, ``alt``, optional ``mask``.

    Julia writes arrays column-major, so h5py sees ``map`` as (len(xx), len(yy)) and it is
    transposed; a (len(yy), len(xx)) map from a row-major writer is kept. A square map is
    taken to be Julia's, transposed. Node units follow :func:`node_units`.
    """
    return _from_fields(path, _h5_fields(path), column_major=True, fmt="magnav-h5")


def read_magnav_csv(path: Path) -> SourceGrid:
    """A MagNav CSV folder (or its ``map.csv``): ``map.csv`` with one row per ``yy.csv``
    latitude and one column per ``xx.csv`` longitude, ``alt.csv`` and optional ``mask.csv``."""
    import pandas as pd

    folder = path if path.is_dir() else path.parent
    fields: dict[str, Any] = {}
    for name in FIELDS:
        file = folder / f"{name}.csv"
        if file.is_file():
            fields[name] = pd.read_csv(file, header=None, dtype=float).to_numpy()
        elif name in _REQUIRED:
            raise MapFileError(folder, f"a MagNav CSV folder needs {name}.csv, which is missing")
    return _from_fields(folder, fields, column_major=False, fmt="magnav-csv")


def read_mat(path: Path) -> SourceGrid:
    """A MATLAB ``.mat`` map with ``map``, ``xx``, ``yy``, ``alt`` (optional ``mask``).

    v5/v7 files are read with :func:`scipy.io.loadmat`, where ``map`` has MATLAB's own
    (rows, columns) = (yy, xx) orientation. v7.3 files are HDF5 (a 512-byte "MATLAB 7.3"
    header first) read with h5py, which sees MATLAB's column-major arrays transposed, as
    Julia's. Node units follow :func:`node_units`.
    """
    with path.open("rb") as f:
        head = f.read(16)
    if head.startswith(b"MATLAB 7.3"):
        return _from_fields(path, _h5_fields(path), column_major=True, fmt="mat")
    from scipy.io import loadmat

    try:
        content = loadmat(path, simplify_cells=True)
    except (NameError, AttributeError) as err:
        # scipy's own bugs on a damaged array header (an UnboundLocalError for an unknown
        # array class): still a file that cannot be read, not a coopnav error.
        raise MapFileError(
            path, f"cannot be read as MATLAB MAT: damaged array header ({err}); re-export it"
        ) from err
    return _from_fields(path, _find_fields(path, content), column_major=False, fmt="mat")


def _h5_fields(path: Path) -> dict[str, Any]:
    import h5py

    with h5py.File(path, "r") as f:
        groups = [f, *(g for g in f.values() if isinstance(g, h5py.Group))]
        for group in groups:
            if all(isinstance(group.get(name), h5py.Dataset) for name in _REQUIRED):
                return {n: np.asarray(group[n][()]) for n in FIELDS if n in group}
    raise MapFileError(path, "no map, xx and yy datasets (at the top or in one group)")


def _find_fields(path: Path, content: Mapping[str, Any]) -> Mapping[str, Any]:
    candidates = [content, *(v for v in content.values() if isinstance(v, dict))]
    for fields in candidates:
        if all(name in fields for name in _REQUIRED):
            return fields
    names = ", ".join(k for k in content if not k.startswith("__")) or "none"
    raise MapFileError(
        path, f"no map, xx and yy variables (at the top or in one struct); has {names}"
    )


def _from_fields(
    path: Path, fields: Mapping[str, Any], column_major: bool, fmt: str
) -> SourceGrid:
    xx = np.asarray(fields["xx"], dtype=float).ravel()
    yy = np.asarray(fields["yy"], dtype=float).ravel()
    values = _oriented(path, "map", fields["map"], xx.size, yy.size, column_major)
    if "mask" in fields:
        mask = _oriented(path, "mask", fields["mask"], xx.size, yy.size, column_major)
        values = np.where(mask != 0, values, np.nan)
    x, y, geographic, unit = node_units(xx, yy)
    altitude = altitude_from(path, fields.get("alt"), "alt")
    attrs = {"format": fmt, "node_units": unit}
    return SourceGrid(values, x, y, geographic=geographic, altitude_m=altitude,
                      source=str(path), attrs=attrs)


def _oriented(
    path: Path, name: str, array: Any, nx: int, ny: int, column_major: bool
) -> NDArray[np.float64]:
    """``array`` as (ny, nx): transposed when stored (nx, ny) (always so when square and
    written column-major)."""
    grid = np.asarray(array, dtype=float)
    if grid.ndim != 2:
        grid = np.squeeze(grid)
    if grid.shape == (ny, nx) and not (column_major and nx == ny):
        return grid
    if grid.shape == (nx, ny):
        return grid.T
    raise MapFileError(
        path, f"{name} is {' x '.join(map(str, grid.shape))} but xx has {nx} and yy {ny} values"
    )
