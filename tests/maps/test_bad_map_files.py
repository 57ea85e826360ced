"""Bad map files, property-based: empty, truncated real files, random bytes under every known
extension, grids of wrong shapes and all-NaN grids. ``load_map`` either returns a map or raises
a one-line :class:`CoopnavError` naming the file, never another exception and never hangs;
``coopnav map info`` exits with status 2 and one line naming the file."""

from __future__ import annotations

import contextlib
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import h5py
import hypothesis.strategies as st
import netCDF4
import numpy as np
import pytest
import rasterio
import scipy.io
import xarray as xr
from hypothesis import HealthCheck, given, settings
from rasterio.transform import from_origin

from bad_inputs import tried
from cli_helpers import assert_user_error, run
from coopnav.errors import CoopnavError, MapFileError
from coopnav.maps import load_map
from coopnav.maps._formats import EXTENSIONS, HDF5_SIGNATURE
from coopnav.maps._read_netcdf import check_classic_header

#: Seconds one file may take to be read or refused: a hang fails the test instead of the run.
READ_LIMIT_S = 20
#: Side of the Kansas corner written in the other formats (the real grid is 100 x 100).
SIDE = 24
#: The extensions the issue names; every one is a key of the loaders' table.
KNOWN = (".nc", ".grd", ".tif", ".gxf", ".h5", ".mat", ".csv", ".xyz", ".txt")
#: Binary formats: a cut file of these must be refused (a cut text file may still be a grid).
BINARY = (".nc", ".nc3", ".grd", ".tif", ".h5", ".mat")
#: First bytes of the formats the loaders recognise by content.
SIGNATURES = [b"", HDF5_SIGNATURE, b"CDF\x01", b"CDF\x02", b"CDF\x05", b"II*\x00", b"MM\x00*",
              b"MATLAB 5.0 MAT-file", b"MATLAB 7.3 MAT-file", b"#GRID\n", b"#POINTS\n3\n",
              b"x y z\n", b"1 2 3\n"]

settings.register_profile("bad-maps", deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


class ReadTimeoutError(Exception):
    """A read ran past :data:`READ_LIMIT_S`."""


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise ReadTimeoutError(f"no answer in {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def load_or_refuse(path: Path, must_refuse: bool = False,
                   altitude_m: float | None = None) -> CoopnavError | None:
    """Read ``path``: a map, or a one-line :class:`CoopnavError` naming the file (returned)."""
    try:
        with time_limit(READ_LIMIT_S):
            load_map(path, altitude_m=altitude_m)
    except CoopnavError as err:
        text = str(err)
        assert "\n" not in text and text, text
        assert path.name in text, text
        return err
    assert not must_refuse, f"{path.name} was read as a map"
    return None


@pytest.fixture(scope="module")
def real_files(kansas_dir, tmp_path_factory) -> dict[str, Path]:
    """The real Kansas files, and a corner of the grid written in every known format."""
    if not (kansas_dir / "map.h5").is_file():
        pytest.skip(f"the Kansas grid is not at {kansas_dir}")
    folder = tmp_path_factory.mktemp("real")
    shutil.copy(kansas_dir / "map.h5", folder / "kansas.h5")
    with h5py.File(kansas_dir / "map.h5", "r") as f:
        values = f["map"][()].T[:SIDE, :SIDE]
        lon, lat = f["xx"][()][:SIDE], f["yy"][()][:SIDE]
    da = xr.DataArray(values, dims=("lat", "lon"), name="anomaly",
                      coords={"lon": lon, "lat": lat}, attrs={"altitude_m": 305.0})
    da.to_netcdf(folder / "kansas.nc")
    da.to_netcdf(folder / "kansas.nc3", format="NETCDF3_64BIT")
    _write_gmt4(folder / "kansas.grd", values, lon, lat)
    _write_tiff(folder / "kansas.tif", values, lon, lat)
    scipy.io.savemat(folder / "kansas.mat", {"map": values, "xx": lon, "yy": lat, "alt": 305.0})
    lines = ["#POINTS", str(SIDE), "#ROWS", str(SIDE), "#PTSEPARATION", _num(lon[1] - lon[0]),
             "#RWSEPARATION", _num(lat[1] - lat[0]), "#XORIGIN", _num(lon[0]), "#YORIGIN",
             _num(lat[0]), "#GRID", *(" ".join(map(_num, row)) for row in values)]
    (folder / "kansas.gxf").write_text("\n".join(lines) + "\n")
    rows = [f"{_num(x)} {_num(y)} {_num(values[j, i])}" for j, y in enumerate(lat)
            for i, x in enumerate(lon)]
    (folder / "kansas.xyz").write_text("lon lat anomaly\n" + "\n".join(rows) + "\n")
    (folder / "kansas.csv").write_text("lon,lat,anomaly\n" + "\n".join(
        r.replace(" ", ",") for r in rows) + "\n")
    files = {path.suffix: path for path in folder.iterdir()}
    # Once without the time limit: a fresh checkout compiles the readers' numba kernels here,
    # which on a busy machine takes longer than any read may.
    for path in files.values():
        load_map(path, altitude_m=305.0)
    for path in files.values():
        assert load_or_refuse(path, altitude_m=305.0) is None, f"the intact {path.name} reads"
    files["map.csv"] = kansas_dir / "map.csv"
    return files


def _num(value: float) -> str:
    return repr(float(value))


def _write_gmt4(path: Path, values: np.ndarray, lon: np.ndarray, lat: np.ndarray) -> None:
    with netCDF4.Dataset(path, "w", format="NETCDF3_CLASSIC") as ds:
        ds.createDimension("side", 2)
        ds.createDimension("xysize", values.size)
        ds.createVariable("x_range", "f8", ("side",))[:] = [lon[0], lon[-1]]
        ds.createVariable("y_range", "f8", ("side",))[:] = [lat[0], lat[-1]]
        ds.createVariable("dimension", "i4", ("side",))[:] = [lon.size, lat.size]
        ds.createVariable("z", "f8", ("xysize",))[:] = values[::-1].ravel()


def _write_tiff(path: Path, values: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    dx, dy = x[1] - x[0], y[1] - y[0]
    with rasterio.open(path, "w", driver="GTiff", width=x.size, height=y.size, count=1,
                       dtype="float64", crs="EPSG:4326",
                       transform=from_origin(x[0] - dx / 2, y[-1] + dy / 2, dx, dy)) as dst:
        dst.write(values[::-1], 1)


def test_the_known_extensions_are_the_loaders():
    assert set(KNOWN) <= set(EXTENSIONS)


@pytest.mark.parametrize("extension", KNOWN)
def test_empty_files_are_refused(tmp_path, extension):
    path = tmp_path / f"empty{extension}"
    path.write_bytes(b"")
    assert "empty" in str(load_or_refuse(path, must_refuse=True))


@settings(parent=settings.get_profile("bad-maps"), max_examples=120)
@given(data=st.data())
def test_truncated_real_files_are_refused_or_read(real_files, tmp_path, data):
    tried("maps: truncated real files")
    name = data.draw(st.sampled_from(sorted(real_files)), label="file")
    original = real_files[name].read_bytes()
    keep = data.draw(st.integers(0, len(original) - 1), label="bytes kept")
    flips = data.draw(st.lists(st.tuples(st.integers(0, max(keep - 1, 0)), st.integers(0, 255)),
                               max_size=5), label="bytes overwritten")
    content = bytearray(original[:keep])
    for position, byte in flips if keep else ():
        content[position] = byte
    suffix = ".nc" if name == ".nc3" else Path(name).suffix
    path = tmp_path / f"cut-{keep}{suffix}"
    path.write_bytes(bytes(content))
    # A cut binary file must be refused; one whose bytes were also changed may still hold a grid.
    load_or_refuse(path, must_refuse=name in BINARY and not flips)


def test_a_header_declaring_billions_of_variables_is_refused_without_allocating(real_files,
                                                                               tmp_path):
    """Found by fuzzing truncated files: netCDF-C allocated what a damaged header declared
    (2.7e9 variables, over 20 GB) and stalled the machine. Read in a child process whose
    address space is capped, so that a regression fails instead of swapping."""
    content = real_files[".nc3"].read_bytes()
    variables = b"\x00\x00\x00\x0b\x00\x00\x00\x03\x00\x00\x00\x03lon"
    assert content.count(variables) == 1
    path = tmp_path / "billions.nc"
    path.write_bytes(content.replace(variables, b"\x00\x00\x00\x0b\xa3\x00\x00\x03" +
                                     variables[8:]))
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30));"
            "from coopnav.maps import load_map; from coopnav.errors import MapFileError\n"
            "try:\n load_map(sys.argv[1])\nexcept MapFileError as err:\n print(err)")
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "declares 2734686211 variables" in done.stdout, done.stdout


@pytest.mark.parametrize("fmt", ["NETCDF3_CLASSIC", "NETCDF3_64BIT_OFFSET",
                                 "NETCDF3_64BIT_DATA"])
def test_the_classic_header_check_passes_intact_files_of_every_variant(tmp_path, fmt):
    path = tmp_path / "intact.nc"
    with netCDF4.Dataset(path, "w", format=fmt) as ds:
        ds.createDimension("x", 3)
        ds.createDimension("y", 2)
        ds.title = "three by two"
        var = ds.createVariable("anomaly", "f8", ("y", "x"))
        var.units = "nT"
        var[:] = np.arange(6.0).reshape(2, 3)
    check_classic_header(path)
    cut = tmp_path / "cut.nc"
    cut.write_bytes(path.read_bytes()[:40])
    with pytest.raises(MapFileError, match="header"):
        check_classic_header(cut)


def test_a_mat_file_with_an_unknown_array_class_is_refused(real_files, tmp_path):
    """Found by fuzzing: scipy's loadmat raised UnboundLocalError on an array class it does
    not know (byte 144 of this file is the class of the first array)."""
    content = bytearray(real_files[".mat"].read_bytes())
    content[144] = 176
    path = tmp_path / "class.mat"
    path.write_bytes(bytes(content))
    with pytest.raises(UnboundLocalError):
        scipy.io.loadmat(path, simplify_cells=True)
    assert "cannot be read as MATLAB MAT" in str(load_or_refuse(path, must_refuse=True))


def test_a_damaged_classic_netcdf_header_is_refused(real_files, tmp_path):
    """Found by the test above: bytes of a GMT-4 header that are not UTF-8 made the format
    sniffer raise UnicodeDecodeError."""
    content = bytearray(real_files[".grd"].read_bytes()[:77])
    content[19], content[24] = 133, 0x9F  # a dimension name 133 bytes long, not UTF-8
    path = tmp_path / "probe.grd"
    path.write_bytes(bytes(content))
    with pytest.raises(UnicodeDecodeError):
        netCDF4.Dataset(path)
    path = tmp_path / "damaged.grd"
    path.write_bytes(bytes(content))
    load_or_refuse(path, must_refuse=True)


@settings(parent=settings.get_profile("bad-maps"), max_examples=150)
@given(extension=st.sampled_from(KNOWN), head=st.sampled_from(SIGNATURES),
       body=st.binary(max_size=3000))
def test_random_bytes_under_every_extension_are_refused(tmp_path, extension, head, body):
    tried("maps: random bytes")
    path = tmp_path / f"noise{extension}"
    path.write_bytes(head + body)
    load_or_refuse(path)


shapes = st.lists(st.integers(0, 4), min_size=0, max_size=3).map(tuple)


@settings(parent=settings.get_profile("bad-maps"), max_examples=80)
@given(shape=shapes, nx=st.integers(0, 5), ny=st.integers(0, 5),
       fmt=st.sampled_from(["h5", "mat", "nc"]))
def test_grids_of_wrong_shapes_are_refused_or_read(tmp_path, shape, nx, ny, fmt):
    tried("maps: wrong shapes")
    values = np.arange(float(np.prod(shape, dtype=int))).reshape(shape)
    xx = 1000.0 * np.arange(nx)
    yy = 1000.0 * np.arange(ny)
    path = tmp_path / f"shape.{fmt}"
    if fmt == "h5":
        with h5py.File(path, "w") as f:
            f["map"], f["xx"], f["yy"], f["alt"] = values, xx, yy, 305.0
    elif fmt == "mat":
        scipy.io.savemat(path, {"map": values, "xx": xx, "yy": yy, "alt": 305.0})
    else:
        dims = tuple(f"d{i}" for i in range(values.ndim))
        xr.Dataset({"anomaly": (dims, values)}).to_netcdf(path)
    load_or_refuse(path)


@settings(parent=settings.get_profile("bad-maps"), max_examples=60)
@given(ny=st.integers(1, 6), nx=st.integers(1, 6),
       fill=st.sampled_from([np.nan, np.inf, -np.inf]), some=st.booleans())
def test_all_nan_and_infinite_grids_are_refused(tmp_path, ny, nx, fill, some):
    tried("maps: all-NaN or infinite grids")
    values = np.full((ny, nx), fill)
    if some and np.isinf(fill):
        values[0, 0] = 1.0  # one finite value among infinities: still refused
    da = xr.DataArray(values, dims=("y", "x"), name="anomaly",
                      coords={"x": 500.0 * np.arange(nx), "y": 500.0 * np.arange(ny)})
    path = tmp_path / "blank.nc"
    da.to_netcdf(path)
    load_or_refuse(path, must_refuse=True)


@settings(parent=settings.get_profile("bad-maps"), max_examples=25)
@given(extension=st.sampled_from(KNOWN), head=st.sampled_from(SIGNATURES),
       body=st.binary(max_size=500), keep=st.floats(0, 1))
def test_map_info_on_a_bad_file_exits_2_naming_it(real_files, tmp_path, extension, head, body,
                                                  keep):
    tried("maps: coopnav map info")
    cut = {".nc": ".nc", ".grd": ".grd", ".tif": ".tif", ".h5": ".h5", ".mat": ".mat"}
    path = tmp_path / f"bad{extension}"
    if extension in cut and keep < 0.5:
        original = real_files[cut[extension]].read_bytes()
        path.write_bytes(original[: int(keep * len(original))])
    else:
        path.write_bytes(head + body)
    if load_or_refuse(path) is None:
        return
    assert_user_error(run("map", "info", path), path.name)
