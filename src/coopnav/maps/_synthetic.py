"""Seeded synthetic anomaly maps with a crustal power spectrum, cached on disk.

The field is white noise filtered in the wavenumber domain so that its power spectrum is
``P(k) ~ k^-beta exp(-2 k h)`` at a reference altitude, the model real crustal fields follow
(Spector and Grant, 1970); see :func:`coopnav.maps.fit_crustal_spectrum`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import platformdirs
import xarray as xr
from numpy.typing import NDArray

from coopnav.errors import CoopnavError
from coopnav.maps._map import MagneticMap
from coopnav.maps._spectrum import wavenumber_grid

#: Bump when the generator's output for given parameters changes, so old cache files miss.
CACHE_FORMAT_VERSION = 1
#: Environment variable naming coopnav's cache folder; maps go in its ``maps`` subfolder.
CACHE_DIR_ENV = "COOPNAV_CACHE_DIR"

#: Default map size: the paper's 1 h flights cover about 180 km east, 216 km at the 60 m/s top
#: reference speed, on lanes 1 km apart for up to 16 UAVs (docs/method.md section 5), with margins.
DEFAULT_WIDTH_KM = 300.0
DEFAULT_HEIGHT_KM = 80.0
#: Node spacing: at 305 m the spectrum's exp(-2 k h) factor is below 1e-6 by k = 4e-3 rad/m
#: (1.6 km wavelength), so 200 m nodes resolve all the field's power.
DEFAULT_SPACING_M = 200.0
#: Field std at the reference altitude: the 200 nT of the prototype map of docs/method.md
#: section 4, within 15 % of the Kansas grid's 235 nT at 305 m (docs/method.md section 7). A
#: k^-2.6 spectrum keeps most
#: variance in the longest wavelengths a grid holds, so Kansas-sized 86 km windows of the
#: default map vary less: 158 +- 21 nT over seeds 0-19.
DEFAULT_STD_NT = 200.0
#: The paper's survey altitude, 305 m (docs/method.md section 7), used as both flight and
#: reference.
DEFAULT_ALTITUDE_M = 305.0
#: Spectral slope and effective source depth (m below the reference altitude) of the Kansas
#: grid, docs/method.md section 7. Refitting it with ``radial_power_spectrum(taper="hann")`` and
#: ``fit_crustal_spectrum`` gives beta 2.49 +- 0.35 and h 1695 +- 177 m (1 sigma from the fit
#: residuals, correlation -0.92), so the rounded values of docs/method.md section 7 lie well
#: inside the fit's error.
DEFAULT_BETA = 2.6
DEFAULT_DEPTH_M = 1700.0

#: Accepted node spacings (m): from finer than any aeromagnetic survey resolves to coarser
#: than map matching at flight altitude can use.
SPACING_RANGE_M = (10.0, 5000.0)
#: Largest standard deviation of a synthetic map, nT: a hundred times the strongest crustal
#: anomalies, far beyond any real field (and far below where the scaling overflows).
MAX_STD_NT = 1e6
#: Fewer nodes per axis leave too few wavenumbers to shape a spectrum.
MIN_NODES_PER_AXIS = 16
#: Largest grid: 50 M nodes take about 2 GB of working memory in the transforms.
MAX_NODES = 50_000_000


@dataclass(frozen=True)
class _SyntheticParams:
    """The validated parameters of one synthetic map."""

    seed: int
    width_km: float
    height_km: float
    spacing_m: float
    std_nt: float
    altitude_m: float
    beta: float
    depth_m: float
    reference_altitude_m: float

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``: enough nodes from 0 to cover the width and height."""
        return _nodes(self.height_km, self.spacing_m), _nodes(self.width_km, self.spacing_m)

    @property
    def canonical(self) -> str:
        """Every parameter plus the cache format and NumPy version (whose random streams and
        transforms make the values), as one exact string: the cache key."""
        fields = {**self.__dict__, "format": CACHE_FORMAT_VERSION, "numpy": np.__version__}
        return json.dumps(fields, sort_keys=True)

    @property
    def source(self) -> str:
        """Provenance string naming the generator and its parameters."""
        return (
            f"synthetic(seed={self.seed}, beta={self.beta:g}, depth_m={self.depth_m:g}, "
            f"std_nt={self.std_nt:g}, altitude_m={self.altitude_m:g}, "
            f"reference_altitude_m={self.reference_altitude_m:g}, width_km={self.width_km:g}, "
            f"height_km={self.height_km:g}, spacing_m={self.spacing_m:g})"
        )

    @property
    def attrs(self) -> dict[str, str]:
        """Map attributes recording every parameter exactly."""
        params = {name: repr(value) for name, value in self.__dict__.items()}
        return {
            **params,
            "generator": "coopnav.maps.synthetic_map",
            "spectrum": "P(k) ~ k^-beta exp(-2 k depth_m) at reference_altitude_m, "
            "times exp(-2 k (altitude_m - reference_altitude_m))",
            "synthetic_key": self.canonical,
        }


def synthetic_map(
    seed: int = 0,
    width_km: float = DEFAULT_WIDTH_KM,
    height_km: float = DEFAULT_HEIGHT_KM,
    spacing_m: float = DEFAULT_SPACING_M,
    std_nt: float = DEFAULT_STD_NT,
    altitude_m: float = DEFAULT_ALTITUDE_M,
    beta: float = DEFAULT_BETA,
    depth_m: float = DEFAULT_DEPTH_M,
    reference_altitude_m: float = DEFAULT_ALTITUDE_M,
    cache: bool = True,
) -> MagneticMap:
    """A seeded, periodic Gaussian random anomaly map with a crustal power spectrum.

    White noise from ``numpy.random.default_rng(seed)`` is filtered in the wavenumber domain
    to the power spectrum ``k^-beta exp(-2 k depth_m)`` (k the radial wavenumber in rad/m, the
    k = 0 term zero) and scaled to a std of exactly ``std_nt`` at ``reference_altitude_m``. At
    another altitude the same draw is filtered by ``exp(-k (altitude_m - reference_altitude_m))``
    too, so a higher map is exactly the reference map continued upward on the periodic grid
    (``upward_continue(..., pad="none")``). Lower altitudes, down to 0 m, are allowed while they
    do not go below the sources (``altitude_m >= reference_altitude_m - depth_m``).

    Parameters
    ----------
    seed
        Seed of the noise draw, an integer >= 0.
    width_km, height_km
        Extent east and north in km; nodes run from 0 in steps of ``spacing_m`` until they
        cover it (the last node may lie up to one spacing beyond).
    spacing_m
        Node spacing in metres, 10 to 5000.
    std_nt
        Standard deviation of the field at the reference altitude, nT.
    altitude_m
        Altitude of the map above ground, m.
    beta
        Spectral slope, > 0.
    depth_m
        Effective source depth below the reference altitude, m.
    reference_altitude_m
        Altitude at which the spectrum and the std hold, m.
    cache
        Read the map from, and write it to, the cache folder: ``$COOPNAV_CACHE_DIR/maps`` if
        that variable is set, else the user cache folder's ``coopnav/maps``. The file name is a
        hash of every parameter; a damaged file is regenerated.

    Returns
    -------
    MagneticMap
        ``x_m`` from 0 east and ``y_m`` from 0 north, a local frame (``crs`` None); ``attrs``
        hold every parameter.

    Raises
    ------
    CoopnavError
        If a parameter is out of range; the message names it.
    """
    params = _checked_params(
        seed, width_km, height_km, spacing_m, std_nt, altitude_m, beta, depth_m,
        reference_altitude_m,
    )
    if not isinstance(cache, bool):
        raise CoopnavError(f"synthetic map: cache must be True or False, got {cache!r}")
    if not cache:
        return _as_map(_synthetic_field(params), params)
    path = cache_path(params)
    cached = _read_cached(path, params)
    if cached is not None:
        return _as_map(cached, params)
    result = _as_map(_synthetic_field(params), params)
    _write_cache(result, path)
    return result


def default_map(altitude_m: float = DEFAULT_ALTITUDE_M) -> MagneticMap:
    """The embedded default map used when no map file is given: :func:`synthetic_map` with its
    defaults (seed 0, 300 km x 80 km at 200 m, 200 nT, beta 2.6, depth 1.7 km below 305 m) at
    ``altitude_m``."""
    return synthetic_map(altitude_m=altitude_m)


def cache_dir() -> Path:
    """The folder of cached synthetic maps (``$COOPNAV_CACHE_DIR/maps`` or the user cache's)."""
    root = os.environ.get(CACHE_DIR_ENV) or platformdirs.user_cache_dir("coopnav")
    return Path(root) / "maps"


def cache_path(params: _SyntheticParams) -> Path:
    """The cache file of one parameter set, named by a hash of :attr:`canonical`."""
    digest = hashlib.sha256(params.canonical.encode()).hexdigest()[:24]
    return cache_dir() / f"synthetic-{digest}.nc"


def _synthetic_field(params: _SyntheticParams) -> NDArray[np.float64]:
    """The anomaly grid (nT) of one parameter set: filtered white noise, as documented in
    :func:`synthetic_map`."""
    ny, nx = params.shape
    noise = np.random.default_rng(params.seed).standard_normal((ny, nx))
    k = wavenumber_grid((ny, nx), params.spacing_m, params.spacing_m)
    positive = k > 0
    log_amplitude = np.full(k.shape, -np.inf)
    log_amplitude[positive] = (
        -0.5 * params.beta * np.log(k[positive]) - k[positive] * params.depth_m
    )
    # The largest amplitude is set to 1 before exponentiating: the std scaling below makes the
    # overall factor irrelevant, and steep slopes would otherwise overflow.
    log_amplitude -= log_amplitude[positive].max()
    noise_spectrum = np.fft.rfft2(noise)
    reference = np.fft.irfft2(noise_spectrum * np.exp(log_amplitude), s=(ny, nx))
    scale = params.std_nt / reference.std()
    dz = params.altitude_m - params.reference_altitude_m
    if dz == 0:
        return np.asarray(reference * scale)
    # One exponent keeps exp(-k dz) for dz < 0 from overflowing before the source-depth decay
    # is applied; the parameter check keeps depth_m + dz >= 0.
    continued = np.fft.irfft2(noise_spectrum * np.exp(log_amplitude - k * dz), s=(ny, nx))
    return np.asarray(continued * scale)


def _as_map(values: NDArray[np.float64], params: _SyntheticParams) -> MagneticMap:
    ny, nx = params.shape
    return MagneticMap(
        anomaly_nt=values,
        x_m=np.arange(nx, dtype=np.float64) * params.spacing_m,
        y_m=np.arange(ny, dtype=np.float64) * params.spacing_m,
        altitude_m=params.altitude_m,
        crs=None,
        source=params.source,
        attrs=params.attrs,
    )


def _read_cached(path: Path, params: _SyntheticParams) -> NDArray[np.float64] | None:
    """The anomaly grid of a cache file, or None when it is missing, unreadable or not
    exactly this parameter set's map."""
    if not path.is_file():
        return None
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            anomaly = ds["anomaly"]
            key = anomaly.attrs.get("synthetic_key")
            values = np.asarray(anomaly.transpose("y", "x").values, dtype=np.float64)
    except (OSError, ValueError, KeyError, RuntimeError):
        return None
    if key != params.canonical or values.shape != params.shape or not np.isfinite(values).all():
        return None
    return values


def _write_cache(synthetic: MagneticMap, path: Path) -> None:
    """Write the map to the cache; a cache that cannot be written costs only a regeneration."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        synthetic.to_netcdf(path)
    except (OSError, CoopnavError) as err:
        warnings.warn(
            f"{path}: synthetic map not cached ({err}); it will be generated again next time",
            RuntimeWarning,
            stacklevel=3,
        )


def _checked_params(
    seed: object, width_km: object, height_km: object, spacing_m: object, std_nt: object,
    altitude_m: object, beta: object, depth_m: object, reference_altitude_m: object,
) -> _SyntheticParams:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise CoopnavError(f"synthetic map: seed must be an integer >= 0, got {seed!r}")
    params = _SyntheticParams(
        seed=int(seed),
        width_km=_finite("width_km", width_km, " km"),
        height_km=_finite("height_km", height_km, " km"),
        spacing_m=_finite("spacing_m", spacing_m, " m"),
        std_nt=_finite("std_nt", std_nt, " nT"),
        altitude_m=_finite("altitude_m", altitude_m, " m", allow_zero=True),
        beta=_finite("beta", beta, ""),
        depth_m=_finite("depth_m", depth_m, " m", allow_zero=True),
        reference_altitude_m=_finite(
            "reference_altitude_m", reference_altitude_m, " m", allow_zero=True
        ),
    )
    if params.std_nt > MAX_STD_NT:
        raise CoopnavError(
            f"synthetic map: std_nt must be at most {MAX_STD_NT:g} nT (crustal anomalies "
            f"reach thousands), got {params.std_nt:g}"
        )
    low, high = SPACING_RANGE_M
    if not low <= params.spacing_m <= high:
        raise CoopnavError(
            f"synthetic map: spacing_m must be between {low:g} and {high:g} m, "
            f"got {params.spacing_m:g}"
        )
    for name, size_km in (("width_km", params.width_km), ("height_km", params.height_km)):
        # Checked before counting the nodes: a huge extent (1e308 km) overflows the count.
        if size_km * 1e3 / params.spacing_m > MAX_NODES:
            raise CoopnavError(
                f"synthetic map: {name}={size_km:g} at spacing_m={params.spacing_m:g} makes "
                f"over the {MAX_NODES:,} nodes allowed; use a smaller map or a coarser spacing"
            )
    ny, nx = params.shape
    for name, nodes in (("width_km", nx), ("height_km", ny)):
        if nodes < MIN_NODES_PER_AXIS:
            raise CoopnavError(
                f"synthetic map: {name} spans {nodes} nodes at spacing_m={params.spacing_m:g}; "
                f"at least {MIN_NODES_PER_AXIS} are needed"
            )
    if nx * ny > MAX_NODES:
        raise CoopnavError(
            f"synthetic map: width_km x height_km at spacing_m={params.spacing_m:g} make "
            f"{nx} x {ny} nodes, over the {MAX_NODES:,} allowed; use a coarser spacing"
        )
    if params.altitude_m < params.reference_altitude_m - params.depth_m:
        raise CoopnavError(
            f"synthetic map: altitude_m={params.altitude_m:g} is below the sources at "
            f"reference_altitude_m - depth_m = "
            f"{params.reference_altitude_m - params.depth_m:g} m"
        )
    return params


def _finite(name: str, value: object, unit: str, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0, or >= 0 when ``allow_zero``."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or number < 0 or (
        number == 0 and not allow_zero
    ):
        bound = ">= 0" if allow_zero else "> 0"
        raise CoopnavError(
            f"synthetic map: {name} must be a finite number {bound}{unit}, got {value!r}"
        )
    return number


def _nodes(size_km: float, spacing_m: float) -> int:
    """Nodes from 0 in steps of ``spacing_m`` until they cover ``size_km``; the rounding keeps
    float error in an exact ratio (300 km / 200 m) from adding a node."""
    return math.ceil(round(size_km * 1e3 / spacing_m, 9)) + 1
