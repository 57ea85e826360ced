"""netCDF and GMT ``.grd`` grids: COARDS/CF grids via xarray, and the legacy GMT-4 layout."""

from __future__ import annotations

import mmap
from pathlib import Path

import numpy as np
import xarray as xr

from coopnav.errors import MapFileError
from coopnav.maps._read_common import altitude_from, looks_geographic, text_attrs
from coopnav.maps._source import SourceGrid

#: Names of the anomaly variable, most specific first; otherwise the one 2-D variable is used.
GRID_NAMES = ("anomaly", "z", "total_field_anomaly", "magnetic_anomaly", "mag", "tmi")
_DEGREE_UNITS = ("degree", "degrees", "degree_east", "degrees_east", "degree_e", "degrees_e",
                 "degree_north", "degrees_north", "degree_n", "degrees_n")
_LON_LAT_STANDARD_NAMES = ("longitude", "latitude", "grid_longitude", "grid_latitude")


def read_netcdf(path: Path) -> SourceGrid:
    """A COARDS/CF netCDF grid (netCDF-3, netCDF-4, or GMT 5+ ``.grd``).

    The grid is the variable ``anomaly`` or ``z`` (GMT), else the file's only 2-D variable.
    Its coordinates are ``x``/``y`` (``easting``/``northing``) in metres, or ``lon``/``lat``
    in degrees; axes whose ``units`` are degrees (``degrees_east``, ...) or whose
    ``standard_name`` is longitude/latitude are read as geographic whatever their names, as
    GMT writes them. A CF ``grid_mapping`` variable's WKT becomes the grid's ``crs``. The
    altitude is the ``altitude_m`` attribute of the variable or of the file.
    """
    _check_not_cut(path)
    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        da = _grid_variable(path, ds).load()
        crs = _grid_mapping_wkt(ds, da)
        alt_source = da.attrs.get("altitude_m", ds.attrs.get("altitude_m"))
        file_attrs = text_attrs(ds.attrs)
    altitude = altitude_from(path, alt_source, "altitude_m attribute")
    da.attrs = {**file_attrs, **da.attrs, "format": "netcdf", "variable": str(da.name)}
    da.attrs.pop("grid_mapping", None)
    if crs is not None:
        da.attrs["crs"] = crs
    return SourceGrid.from_dataarray(
        da, altitude_m=altitude, source=str(path), geographic=_degree_axes(da) or None
    )


#: Bytes of one value of each classic netCDF type (NC_BYTE = 1 ... NC_UINT64 = 11).
_CLASSIC_TYPE_BYTES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}


def check_classic_header(path: Path) -> None:
    """Refuse a classic (CDF-1/2/5) netCDF header whose counts cannot fit in the file.

    netCDF-C allocates what a header declares before reading it: one damaged count (2.7e9
    variables) asks for tens of GB and stalls the machine. Every count is checked against the
    bytes left, as the header grammar (NetCDF Classic Format Specification) is walked.
    """
    with path.open("rb") as f:
        if f.read(4) not in (b"CDF\x01", b"CDF\x02", b"CDF\x05"):
            return
        # Mapped, not read: the header is walked, the data (maybe GB) is only counted.
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            _walk_classic_header(path, data)


def _walk_classic_header(path: Path, data: mmap.mmap) -> None:
    """Walk magic, numrecs, dimensions, global attributes and variables of ``data``."""
    width = 8 if data[3] == 5 else 4
    at = 4 + width  # magic, numrecs

    def number(size: int = width) -> int:
        nonlocal at
        if at + size > len(data):
            raise MapFileError(path, "truncated or damaged: the netCDF header is cut short")
        value = int.from_bytes(data[at:at + size], "big")
        at += size
        return value

    def count(what: str, each: int) -> int:
        n = number()
        if n * each > len(data) - at:
            raise MapFileError(path, f"damaged netCDF header: it declares {n} {what}, more than "
                               f"its {len(data)} bytes can hold")
        return n

    def skip(n_bytes: int) -> None:
        nonlocal at
        at += -(-n_bytes // 4) * 4  # values are padded to 4 bytes

    def attributes() -> None:
        number(4)
        for _ in range(count("attributes", 2 * width + 4)):
            skip(count("name bytes", 1))
            kind = number(4)
            skip(count("attribute values", _CLASSIC_TYPE_BYTES.get(kind, 1)) *
                 _CLASSIC_TYPE_BYTES.get(kind, 1))

    number(4)
    for _ in range(count("dimensions", 2 * width)):
        skip(count("name bytes", 1))
        number()
    attributes()
    number(4)
    for _ in range(count("variables", 5 * width + 8)):
        skip(count("name bytes", 1))
        for _ in range(count("dimension ids", width)):
            number()
        attributes()
        number(4)
        number()
        number(4 if data[3] == 1 else 8)


def _check_not_cut(path: Path) -> None:
    """Refuse a truncated netCDF-3 file: netCDF-C reads its missing end as zeros, while
    scipy's reader, which reads every variable's bytes, notices (netCDF-4 files are HDF5,
    which notices by itself; 64-bit-data CDF5 files are not checked)."""
    check_classic_header(path)
    with path.open("rb") as f:
        magic = f.read(4)
    if magic not in (b"CDF\x01", b"CDF\x02"):
        return
    from scipy.io import netcdf_file

    try:
        with netcdf_file(path, "r", mmap=False):
            pass
    except (ValueError, TypeError, EOFError) as err:
        raise MapFileError(
            path, f"truncated or damaged: its variables' data is cut short ({err})"
        ) from err


def _grid_variable(path: Path, ds: xr.Dataset) -> xr.DataArray:
    """The grid variable, with length-1 dimensions (a single time or band) dropped."""
    squeezed = {str(n): v.squeeze(drop=True) for n, v in ds.data_vars.items()}
    grids = [n for n, v in squeezed.items() if v.ndim == 2]
    for name in GRID_NAMES:
        if name in grids:
            return squeezed[name]
    if len(grids) == 1:
        return squeezed[grids[0]]
    present = ", ".join(f"{n}{tuple(map(str, v.dims))}" for n, v in ds.data_vars.items())
    if not grids:
        raise MapFileError(
            path, f"no 2-D grid variable in the file (variables: {present or 'none'})"
        )
    raise MapFileError(
        path, f"several 2-D variables ({', '.join(grids)}); expected one, or one named "
        f"{' or '.join(GRID_NAMES[:2])}"
    )


def _degree_axes(da: xr.DataArray) -> bool:
    """Whether both dimension coordinates say they are in degrees."""
    def in_degrees(dim: object) -> bool:
        if dim not in da.coords:
            return False
        attrs = da[dim].attrs
        units = str(attrs.get("units", "")).strip().lower()
        return units in _DEGREE_UNITS or str(attrs.get("standard_name", "")).lower() in (
            _LON_LAT_STANDARD_NAMES
        )

    return all(in_degrees(dim) for dim in da.dims)


def _grid_mapping_wkt(ds: xr.Dataset, da: xr.DataArray) -> str | None:
    name = da.attrs.get("grid_mapping") or da.encoding.get("grid_mapping")
    if name is None or name not in ds.variables:
        return None
    mapping = ds[name].attrs
    wkt = mapping.get("crs_wkt") or mapping.get("spatial_ref")
    return None if wkt is None else str(wkt)


def read_gmt_legacy(path: Path) -> SourceGrid:
    """A GMT-4 (pre-5) netCDF grid.

    Variables ``x_range``, ``y_range`` (grid edges), ``spacing``, ``dimension`` (nx, ny) and a
    1-D ``z`` of nx * ny values stored row by row from the top (largest y) row. Node
    registration is the default; ``node_offset = 1`` (on ``z`` or the file) marks pixel
    registration, whose nodes sit half a step inside the ranges. The grid is geographic when
    ``x_range``'s units mention degrees or longitude, or, with GMT's placeholder units, when
    the nodes fit longitude/latitude ranges with steps under 1.
    """
    _check_not_cut(path)
    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        missing = [v for v in ("x_range", "y_range", "dimension", "z") if v not in ds.variables]
        if missing:
            raise MapFileError(path, f"not a GMT-4 grid: no {', '.join(missing)} variable")
        nx, ny = (int(n) for n in np.asarray(ds["dimension"].values).ravel()[:2])
        x_range = np.asarray(ds["x_range"].values, dtype=float).ravel()
        y_range = np.asarray(ds["y_range"].values, dtype=float).ravel()
        z = np.asarray(ds["z"].values, dtype=float).ravel()
        offset = ds["z"].attrs.get("node_offset", ds.attrs.get("node_offset", 0))
        x_units = str(ds["x_range"].attrs.get("units", ""))
        y_units = str(ds["y_range"].attrs.get("units", ""))
        z_attrs = dict(ds["z"].attrs)
        file_attrs = text_attrs(ds.attrs)
        alt_source = z_attrs.get("altitude_m", ds.attrs.get("altitude_m"))
    if nx < 2 or ny < 2 or z.size != nx * ny:
        raise MapFileError(
            path, f"dimension says {nx} x {ny} nodes but z holds {z.size} values"
        )
    pixel = int(np.asarray(offset).ravel()[0]) == 1
    x = _nodes(x_range, nx, pixel)
    y = _nodes(y_range, ny, pixel)
    values = z.reshape(ny, nx)[::-1]
    unit_text = (x_units + " " + y_units).lower()
    placeholder_units = "user" in unit_text or not unit_text.strip()
    geographic = ("degree" in unit_text or "lon" in unit_text) or (
        placeholder_units and looks_geographic(x, y)
    )
    attrs = text_attrs(
        {k: v for k, v in file_attrs.items() if k != "altitude_m"},
        format="gmt-legacy", registration="pixel" if pixel else "node",
        x_units=x_units, y_units=y_units, z_units=str(z_attrs.get("units", "")),
    )
    return SourceGrid(
        values, x, y, geographic=geographic,
        altitude_m=altitude_from(path, alt_source, "altitude_m attribute"),
        source=str(path), attrs=attrs,
    )


def _nodes(edges: np.ndarray, n: int, pixel: bool) -> np.ndarray:
    lo, hi = float(edges[0]), float(edges[1])
    if pixel:
        half = 0.5 * (hi - lo) / n
        lo, hi = lo + half, hi - half
    return np.linspace(lo, hi, n)
