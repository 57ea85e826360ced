"""The map file formats: which reader reads what, how a file's format is recognised, and how
library failures on a bad file become one-line :class:`MapFileError` messages."""

from __future__ import annotations

import re
import struct
import zipfile
from collections.abc import Callable
from pathlib import Path

from coopnav.errors import CoopnavError, MapFileError
from coopnav.maps._read_geotiff import read_geotiff
from coopnav.maps._read_gxf import read_gxf
from coopnav.maps._read_magnav import read_magnav_csv, read_magnav_h5, read_mat
from coopnav.maps._read_netcdf import check_classic_header, read_gmt_legacy, read_netcdf
from coopnav.maps._read_xyz import read_xyz
from coopnav.maps._source import SourceGrid

Reader = Callable[[Path], SourceGrid]

READERS: dict[str, Reader] = {
    "netcdf": read_netcdf,
    "gmt-legacy": read_gmt_legacy,
    "geotiff": read_geotiff,
    "gxf": read_gxf,
    "magnav-h5": read_magnav_h5,
    "magnav-csv": read_magnav_csv,
    "mat": read_mat,
    "xyz": read_xyz,
}

#: How each format is named in messages.
LABELS: dict[str, str] = {
    "netcdf": "netCDF",
    "gmt-legacy": "a GMT-4 netCDF grid",
    "geotiff": "GeoTIFF",
    "gxf": "Geosoft GXF",
    "magnav-h5": "MagNav HDF5",
    "magnav-csv": "a MagNav CSV folder",
    "mat": "MATLAB MAT",
    "xyz": "x-y-value text",
}

#: The format an extension suggests, used only where the content leaves it open.
EXTENSIONS: dict[str, str] = {
    ".nc": "netcdf", ".nc4": "netcdf", ".cdf": "netcdf", ".grd": "netcdf",
    ".tif": "geotiff", ".tiff": "geotiff", ".gxf": "gxf", ".h5": "magnav-h5",
    ".hdf5": "magnav-h5", ".mat": "mat", ".xyz": "xyz", ".txt": "xyz", ".csv": "xyz",
    ".dat": "xyz",
}

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: MATLAB v7.3 files are HDF5 with a 512-byte text header in the HDF5 user block.
MATLAB_USERBLOCK_BYTES = 512
_NETCDF_CLASSIC = (b"CDF\x01", b"CDF\x02", b"CDF\x05")
_TIFF = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_UNKNOWN = (
    "unknown format (not netCDF, GMT grd, GeoTIFF, GXF, MagNav HDF5/CSV, MAT or x-y-value "
    "text); pass --format"
)
_NUMBER_ROW = re.compile(r"^\s*[-+.\deEnNaAiIfF]+(?:[\s,]+[-+.\deEnNaAiIfF]+)+\s*$")
#: Control bytes other than tab, newline, form feed and carriage return: binary content.
_BINARY_BYTES = bytes(set(range(32)) - {9, 10, 12, 13})

#: Exception types that a library raises on a damaged or foreign file.
_FILE_FAILURES = (
    OSError, ValueError, KeyError, IndexError, TypeError, EOFError, RuntimeError,
    OverflowError, zipfile.BadZipFile, struct.error,
)
#: Packages whose own exception classes mean "this file is not what I can read".
_LIBRARIES = frozenset(
    {"h5py", "netCDF4", "rasterio", "rioxarray", "scipy", "pandas", "xarray", "pyproj", "numpy"}
)
_MAX_REASON_CHARS = 200


def sniff(path: Path, head: bytes) -> str:
    """The format of the file at ``path`` from its first bytes ``head``, then its extension.

    Content decides: the HDF5, netCDF, TIFF and MATLAB signatures; then text with a ``#GRID``
    or ``#POINTS`` line (GXF) or of rows of numbers (x-y-value). The extension only breaks
    ties (an HDF5 file that h5py cannot open) and names the expected format in messages.

    Raises
    ------
    MapFileError
        If no format matches.
    """
    ext = path.suffix.lower()
    if head.startswith(b"MATLAB ") and b"MAT-file" in head[:128]:
        return "mat"
    if head.startswith(HDF5_SIGNATURE):
        return _sniff_hdf5(path, ext)
    if head.startswith(_NETCDF_CLASSIC):
        return _sniff_classic_netcdf(path)
    if head.startswith(_TIFF):
        return "geotiff"
    if not any(byte in _BINARY_BYTES for byte in head):
        text = head.decode("latin-1")
        lines = text.splitlines()
        if len(head) >= 4096:
            lines = lines[:-1]  # the last line may be cut by the sniffing window
        if path.name.lower() == "map.csv" and (path.parent / "xx.csv").is_file():
            return "magnav-csv"
        if any(line.lstrip().upper().startswith(("#GRID", "#POINTS")) for line in lines):
            return "gxf"
        if _rows_of_numbers(lines):
            return "xyz"
        if EXTENSIONS.get(ext) in ("gxf", "xyz"):
            return EXTENSIONS[ext]
    hint = EXTENSIONS.get(ext)
    suffix = ""
    if hint:
        suffix = f" (its {ext} extension suggests {LABELS[hint]}, but the content is not)"
    raise MapFileError(path, _UNKNOWN + suffix)


def _sniff_hdf5(path: Path, ext: str) -> str:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            if all(isinstance(f.get(name), h5py.Dataset) for name in ("map", "xx", "yy")):
                return "magnav-h5"
            return "netcdf"
    except _FILE_FAILURES:
        # Damaged: let the reader the extension suggests say what is wrong.
        return "magnav-h5" if EXTENSIONS.get(ext) == "magnav-h5" else "netcdf"


def _sniff_classic_netcdf(path: Path) -> str:
    import netCDF4

    check_classic_header(path)
    try:
        with netCDF4.Dataset(path) as ds:
            names = set(ds.variables)
    except _FILE_FAILURES:
        # Damaged (a cut header, undecodable names): the netCDF reader says what is wrong.
        return "netcdf"
    return "gmt-legacy" if {"dimension", "z", "x_range"} <= names else "netcdf"


def _rows_of_numbers(lines: list[str]) -> bool:
    """Whether the first data lines (after '#' comments and at most one header) are numbers."""
    data = [line for line in lines if line.strip() and not line.lstrip().startswith("#")][:20]
    if data and not _NUMBER_ROW.match(data[0]):
        data = data[1:]
    return bool(data) and all(_NUMBER_ROW.match(line) for line in data)


def read_checked(reader: Reader, path: Path) -> SourceGrid:
    """Run ``reader`` on ``path``; a library's failure on a bad file becomes a one-line
    ``MapFileError`` ("PATH: cannot be read as FORMAT: reason"). A :class:`CoopnavError`
    raised by the reader passes through unchanged."""
    path = Path(path)
    try:
        return reader(path)
    except CoopnavError:
        raise
    except Exception as err:
        if not _is_file_failure(err):
            raise
        label = next((LABELS[name] for name, r in READERS.items() if r is reader), "a map file")
        raise MapFileError(path, f"cannot be read as {label}: {_short_reason(err, path)}") from err


def _is_file_failure(err: Exception) -> bool:
    if isinstance(err, _FILE_FAILURES):
        return True
    return any(cls.__module__.split(".")[0] in _LIBRARIES for cls in type(err).__mro__)


def _short_reason(err: Exception, path: Path) -> str:
    if isinstance(err, OSError) and err.strerror:
        reason = err.strerror
    else:
        reason = next((line.strip() for line in str(err).splitlines() if line.strip()), "")
    reason = reason.replace(f"'{path}'", "the file").replace(str(path), "the file")
    reason = reason.removeprefix(f"{path.name}: ")
    reason = " ".join(reason.split()) or type(err).__name__
    if len(reason) > _MAX_REASON_CHARS:
        reason = reason[: _MAX_REASON_CHARS - 3] + "..."
    return reason
