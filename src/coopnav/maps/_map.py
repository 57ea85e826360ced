"""The magnetic anomaly map type: a total-field anomaly grid in a local metric frame."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from coopnav.errors import CoopnavError
from coopnav.maps import _interp
from coopnav.maps._lattice import as_float_grid, check_grid_content, regular_spacing
from coopnav.maps._stats import grid_summary

Method = Literal["bilinear", "bicubic"]
Outside = Literal["nan", "clamp"]
Padding = Literal["none", "zero", "edge", "reflect"]

#: Batches smaller than this are interpolated on one thread: waking numba's thread pool
#: costs more than the work (0.1 to 4 ms a call on a busy 2-core machine, against ~10 us).
PARALLEL_MIN_POINTS = 20_000
#: Longest source a map's repr shows, characters: the repr stays one short line.
REPR_SOURCE_CHARS = 80


@dataclass(frozen=True, eq=False)
class KernelGrid:
    """A map's grid laid out for the compiled interpolation kernels.

    Pass the fields straight to :func:`coopnav.maps.bilinear_at` and friends from numba code:
    ``values`` is C-contiguous (rows = y, columns = x), ``x0_m``/``y0_m`` the first node,
    ``inv_dx``/``inv_dy`` the inverse spacings in 1/m.
    """

    values: NDArray[np.floating[Any]]
    x0_m: float
    y0_m: float
    inv_dx: float
    inv_dy: float


@dataclass(frozen=True, eq=False)
class MagneticMap:
    """A total-field magnetic anomaly map on a regular grid in a local metric frame.

    Parameters
    ----------
    anomaly_nt
        Anomaly values in nT, shape ``(ny, nx)``; rows follow ``y_m``, columns ``x_m``.
        NaN marks holes. Stored as a read-only float64 copy.
    x_m, y_m
        Node coordinates in metres, x east and y north, strictly increasing and regular.
    altitude_m
        Altitude of the grid above ground in metres (>= 0).
    crs
        The metric frame as a PROJ or WKT string (for example a transverse Mercator about the
        map centre), or ``None`` for a local frame with no geographic reference.
    source
        Provenance: the file or process the map came from.
    lon, lat
        Geographic coordinates (degrees) of every node, shape ``(ny, nx)``, when the map was
        made from a geographic grid; otherwise ``None``.
    attrs
        Further provenance (credits, processing history), copied into written files.
    """

    anomaly_nt: NDArray[np.float64]
    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    altitude_m: float
    crs: str | None = None
    source: str = "unknown"
    lon: NDArray[np.float64] | None = None
    lat: NDArray[np.float64] | None = None
    attrs: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"map from {self.source}"
        values = as_float_grid(self.anomaly_nt)
        x = as_float_grid(self.x_m)
        y = as_float_grid(self.y_m)
        if values.ndim != 2:
            raise CoopnavError(f"{where}: anomaly grid must be 2-D, got shape {values.shape}")
        if values.shape != (y.size, x.size):
            raise CoopnavError(
                f"{where}: grid shape {values.shape} does not match y ({y.size}) by x ({x.size})"
            )
        regular_spacing(x, "x", where)
        regular_spacing(y, "y", where)
        check_grid_content(values, self.altitude_m, where)
        object.__setattr__(self, "anomaly_nt", values)
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "y_m", y)
        object.__setattr__(self, "altitude_m", float(self.altitude_m))
        object.__setattr__(self, "attrs", dict(self.attrs))
        for name in ("lon", "lat"):
            coord = getattr(self, name)
            if coord is not None:
                coord = as_float_grid(coord)
                if coord.shape != values.shape:
                    raise CoopnavError(f"{where}: {name} must have the grid's shape {values.shape}")
                object.__setattr__(self, name, coord)

    def __repr__(self) -> str:
        x0, x1, y0, y1 = self.extent_m
        # A long source keeps both ends: a path's file name, a process's first words.
        half = REPR_SOURCE_CHARS // 2 - 2
        source = self.source if len(self.source) <= REPR_SOURCE_CHARS else \
            f"{self.source[:half]}...{self.source[-half:]}"
        return (f"MagneticMap(source={source!r}, shape=({self.ny}, {self.nx}), "
                f"spacing_m=({self.dx_m:.6g}, {self.dy_m:.6g}), "
                f"extent_km=({(x1 - x0) / 1e3:.3g} x {(y1 - y0) / 1e3:.3g}), "
                f"altitude_m={self.altitude_m:g}, nan_fraction={self.nan_fraction:.3g})")

    # -- shape -------------------------------------------------------------------------------

    @property
    def nx(self) -> int:
        """Number of nodes along x (east)."""
        return int(self.x_m.size)

    @property
    def ny(self) -> int:
        """Number of nodes along y (north)."""
        return int(self.y_m.size)

    @property
    def dx_m(self) -> float:
        """Grid spacing along x in metres."""
        return float((self.x_m[-1] - self.x_m[0]) / (self.nx - 1))

    @property
    def dy_m(self) -> float:
        """Grid spacing along y in metres."""
        return float((self.y_m[-1] - self.y_m[0]) / (self.ny - 1))

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid nodes in metres."""
        return (float(self.x_m[0]), float(self.x_m[-1]), float(self.y_m[0]), float(self.y_m[-1]))

    @property
    def nan_fraction(self) -> float:
        """Fraction of grid nodes that are NaN holes."""
        return float(np.isnan(self.anomaly_nt).mean())

    # -- sampling ----------------------------------------------------------------------------

    def kernel_grid(self, dtype: type[np.floating[Any]] = np.float64) -> KernelGrid:
        """The grid laid out for the numba kernels, in float64 or float32 storage."""
        values = np.ascontiguousarray(self.anomaly_nt, dtype=dtype)
        return KernelGrid(
            values, float(self.x_m[0]), float(self.y_m[0]), 1.0 / self.dx_m, 1.0 / self.dy_m
        )

    def interpolate(
        self,
        x_m: ArrayLike,
        y_m: ArrayLike,
        method: Method = "bilinear",
        outside: Outside = "nan",
    ) -> NDArray[np.float64]:
        """Anomaly (nT) at arbitrary points.

        Parameters
        ----------
        x_m, y_m
            Point coordinates in metres, any matching shapes.
        method
            ``"bilinear"`` (default) or ``"bicubic"`` (Keys cubic convolution, a = -1/2).
        outside
            ``"nan"`` returns NaN for points outside the grid; ``"clamp"`` moves them onto the
            nearest edge.
        """
        x, y = _broadcast_points(x_m, y_m)
        grid = self.kernel_grid()
        out = np.empty(x.size)
        kernel = (_interp.interpolate_points if x.size >= PARALLEL_MIN_POINTS
                  else _interp.interpolate_points_serial)
        kernel(
            grid.values, grid.x0_m, grid.y0_m, grid.inv_dx, grid.inv_dy,
            x.ravel(), y.ravel(), _method_code(method), _clamp_flag(outside), out,
        )
        return out.reshape(x.shape)

    def gradient(
        self,
        x_m: ArrayLike,
        y_m: ArrayLike,
        method: Method = "bilinear",
        outside: Outside = "nan",
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Gradient ``(dm/dx, dm/dy)`` of the interpolant in nT/m at arbitrary points.

        The derivative of the same interpolant that :meth:`interpolate` evaluates, so the two
        are consistent. With ``outside="clamp"`` the gradient outside the grid is zero along
        the clamped axis.
        """
        x, y = _broadcast_points(x_m, y_m)
        grid = self.kernel_grid()
        gx = np.empty(x.size)
        gy = np.empty(x.size)
        _interp.gradient_points(
            grid.values, grid.x0_m, grid.y0_m, grid.inv_dx, grid.inv_dy,
            x.ravel(), y.ravel(), _method_code(method), _clamp_flag(outside), gx, gy,
        )
        return gx.reshape(x.shape), gy.reshape(x.shape)

    # -- derived maps ------------------------------------------------------------------------

    def replace(self, **changes: Any) -> MagneticMap:
        """A copy with some fields changed (the map itself is immutable)."""
        return dataclasses.replace(self, **changes)

    def upward(
        self,
        by_m: float | None = None,
        to_m: float | None = None,
        pad: Padding = "reflect",
    ) -> MagneticMap:
        """The map continued upward by ``by_m`` metres or to altitude ``to_m`` metres.

        See :func:`coopnav.maps.upward_continue` for the filter and the padding modes.
        """
        from coopnav.maps._upward import continuation_height, upward_continue

        dz = continuation_height(self.altitude_m, by_m, to_m, where=f"map from {self.source}")
        values = upward_continue(self.anomaly_nt, self.dx_m, self.dy_m, dz, pad, self.source)
        history = _append_history(self.attrs, f"upward continued by {dz:g} m (pad={pad})")
        return self.replace(anomaly_nt=values, altitude_m=self.altitude_m + dz, attrs=history)

    def fill_nan(self) -> MagneticMap:
        """The map with NaN holes filled: linear inside the data's hull, nearest outside."""
        from coopnav.maps._fill import fill_holes

        if self.nan_fraction == 0:
            return self
        filled = fill_holes(self.anomaly_nt)
        history = _append_history(self.attrs, f"filled {self.nan_fraction:.4%} NaN nodes")
        return self.replace(anomaly_nt=filled, attrs=history)

    # -- xarray and files --------------------------------------------------------------------

    def to_dataarray(self) -> xr.DataArray:
        """The map as an ``xarray.DataArray`` named ``anomaly`` with coordinates ``x``, ``y``."""
        coords: dict[str, Any] = {
            "x": ("x", self.x_m.copy(), {"units": "m", "long_name": "easting in the map frame"}),
            "y": ("y", self.y_m.copy(), {"units": "m", "long_name": "northing in the map frame"}),
        }
        if self.lon is not None and self.lat is not None:
            coords["lon"] = (("y", "x"), self.lon.copy(), {"units": "degrees_east"})
            coords["lat"] = (("y", "x"), self.lat.copy(), {"units": "degrees_north"})
        attrs = {
            **self.attrs,
            "units": "nT",
            "long_name": "total-field magnetic anomaly",
            "altitude_m": self.altitude_m,
            "crs": self.crs or "local",
            "source": self.source,
        }
        return xr.DataArray(self.anomaly_nt.copy(), dims=("y", "x"), coords=coords,
                            name="anomaly", attrs=attrs)

    @classmethod
    def from_dataarray(
        cls, da: xr.DataArray, altitude_m: float | None = None, source: str | None = None
    ) -> MagneticMap:
        """A map from a DataArray with metric coordinates ``x``/``y`` (or ``easting``/``northing``).

        Geographic grids (``lon``/``lat`` dimensions) go through
        :meth:`coopnav.maps.SourceGrid.from_dataarray` and :meth:`SourceGrid.to_map`.
        """
        from coopnav.maps._source import SourceGrid

        return SourceGrid.from_dataarray(da, altitude_m=altitude_m, source=source).to_map()

    def to_netcdf(self, path: str | Path) -> Path:
        """Write the map as netCDF (variable ``anomaly``), atomically. Returns the path."""
        from coopnav.atomic import write_dataset

        return write_dataset(self.to_dataarray().to_dataset(), Path(path))

    def stats(self) -> dict[str, Any]:
        """Summary used by ``coopnav map info``: size, spacing, value statistics, provenance."""
        return grid_summary(self.anomaly_nt, self.dx_m, self.dy_m, self.altitude_m, self.crs,
                            self.source)


def _broadcast_points(
    x_m: ArrayLike, y_m: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    x, y = np.broadcast_arrays(np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64))
    return np.array(x, order="C"), np.array(y, order="C")


def _method_code(method: str) -> int:
    codes = {"bilinear": _interp.BILINEAR, "bicubic": _interp.BICUBIC}
    if method not in codes:
        raise CoopnavError(f"interpolation method {method!r} unknown; use bilinear or bicubic")
    return codes[method]


def _clamp_flag(outside: str) -> bool:
    if outside not in ("nan", "clamp"):
        raise CoopnavError(f"outside={outside!r} unknown; use nan or clamp")
    return outside == "clamp"


def _append_history(attrs: Mapping[str, str], step: str) -> dict[str, str]:
    history = attrs.get("history", "")
    return {**attrs, "history": f"{history}; {step}" if history else step}
