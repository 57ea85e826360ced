"""The world of a trial: navigation and truth maps, and where the lanes lie on them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from coopnav.config import Config, MapConfig
from coopnav.errors import CoopnavError
from coopnav.maps import MagneticMap, SourceGrid, default_map, read_grid
from coopnav.vehicles import max_along_track_m

#: Room kept between the outermost lanes and the map's north and south edges, m.
LATERAL_MARGIN_M = 2000.0
#: Room kept beyond the farthest point the reference speeds reach, m: the filters' particles
#: and a speed capped by the vehicle limit must stay on the map.
EAST_MARGIN_M = 2000.0


@dataclass(frozen=True)
class World:
    """The maps of a trial: what the UAVs carry, and what their magnetometers sample."""

    navigation: MagneticMap
    truth: MagneticMap


def load_navigation_map(config: MapConfig) -> MagneticMap:
    """The navigation map at the flight altitude: the file's, or the synthetic default.

    A file that gives no grid altitude takes ``map.grid_altitude_m``. With ``map.fill`` the
    NaN holes are filled (:meth:`MagneticMap.fill_nan`); without, they are flown as they are.
    A map made below the flight altitude is continued up to it (a map with holes must be
    filled for that); one made above is refused. The attributes ``grid_altitude`` and
    ``nan_fraction_in_file`` record, for :func:`map_notes`, where the grid's altitude came
    from and how much of the map was holes.
    """
    if config.path is None:
        return default_map(altitude_m=config.altitude_m)
    grid = read_grid(config.path)
    altitude_m, altitude_from = _grid_altitude(grid, config)
    nav = grid.to_map(projection=config.projection, altitude_m=altitude_m)
    holes = nav.nan_fraction
    if config.fill:
        nav = nav.fill_nan()
    if config.altitude_m < nav.altitude_m:
        raise CoopnavError(
            f"map.altitude_m = {config.altitude_m:g} m is below the map's {nav.altitude_m:g} m "
            f"({config.path}); fly at or above the map altitude"
        )
    if config.altitude_m > nav.altitude_m:
        if nav.nan_fraction > 0:
            raise CoopnavError(
                f"map.altitude_m = {config.altitude_m:g} m is above the map's "
                f"{nav.altitude_m:g} m ({config.path}) and continuing it upward needs a map "
                f"without holes ({holes:.1%} NaN); set map.fill = true, or fly at "
                f"{nav.altitude_m:g} m")
        nav = nav.upward(to_m=config.altitude_m)
    return nav.replace(attrs={**nav.attrs, "nan_fraction_in_file": f"{holes:.6g}",
                              "grid_altitude": f"{altitude_m:g} m from {altitude_from}"})


def _grid_altitude(grid: SourceGrid, config: MapConfig) -> tuple[float, str]:
    """The grid's altitude (m) and where it came from: the file, else ``map.grid_altitude_m``."""
    if grid.altitude_m is None:
        if config.grid_altitude_m is None:
            raise CoopnavError(
                f"{config.path}: the file gives no grid altitude; set map.grid_altitude_m "
                "(the altitude above ground the grid was made at, m)")
        return config.grid_altitude_m, "map.grid_altitude_m"
    if config.grid_altitude_m is not None \
            and not math.isclose(config.grid_altitude_m, grid.altitude_m):
        raise CoopnavError(
            f"map.grid_altitude_m = {config.grid_altitude_m:g} m, but {config.path} gives its "
            f"grid's altitude, {grid.altitude_m:g} m; remove map.grid_altitude_m")
    return grid.altitude_m, "the file"


def map_notes(config: Config, navigation_map: MagneticMap) -> list[str]:
    """What a run flies on, for the command line to print: one line for a map file (its
    size, holes filled or not, where its altitude came from); none for the synthetic default.
    """
    if config.map.path is None:
        return []
    nav = navigation_map
    x0, x1, y0, y1 = nav.extent_m
    holes = float(nav.attrs.get("nan_fraction_in_file", nav.nan_fraction))
    if holes == 0:
        hole_note = "no holes"
    elif config.map.fill:
        hole_note = f"{holes:.0%} holes (NaN) filled (map.fill)"
    else:
        hole_note = (f"{holes:.0%} holes (NaN) flown as they are: a reading over one is dropped "
                     "(map.fill = true fills them)")
    altitude = nav.attrs.get("grid_altitude", f"{nav.altitude_m:g} m")
    return [f"map {config.map.path.name}: {nav.nx} x {nav.ny} nodes {nav.dx_m:.0f} m apart, "
            f"{(x1 - x0) / 1e3:.0f} x {(y1 - y0) / 1e3:.0f} km; grid altitude {altitude}, "
            f"flown at {config.map.altitude_m:g} m; {hole_note}"]


def build_world(config: Config, navigation: MagneticMap, rng: np.random.Generator) -> World:
    """Navigation and truth maps for a trial; the truth per ``map.truth``.

    ``error-field`` adds a seeded Gaussian random field of std ``error_std_nt`` whose
    correlation at distance d is exp(-d^2 / (2 L^2)), L = ``error_correlation_m`` (white
    noise smoothed by a Gaussian kernel, rescaled to the std). With
    ``faults.truth_altitude_offset_m`` the truth is then continued upward by that much: the
    UAVs fly higher than the map they navigate on.
    """
    truth_config = config.map.truth
    if truth_config.kind == "navigation":
        truth = navigation
    elif truth_config.kind == "file":
        assert truth_config.path is not None
        grid = read_grid(truth_config.path)
        if grid.altitude_m is None and config.map.grid_altitude_m is None:
            raise CoopnavError(
                f"map.truth.path {truth_config.path}: the file gives no grid altitude; set "
                "map.grid_altitude_m (used for a map file that gives none)")
        truth = grid.to_map(projection=config.map.projection, altitude_m=grid.altitude_m
                            if grid.altitude_m is not None else config.map.grid_altitude_m)
        if config.map.fill:
            truth = truth.fill_nan()
    else:
        truth = with_error_field(navigation, truth_config.error_std_nt,
                                 truth_config.error_correlation_m, rng)
    if config.faults.truth_altitude_offset_m > 0:
        if truth.nan_fraction > 0:
            raise CoopnavError(
                "faults.truth_altitude_offset_m: continuing the truth map upward needs a map "
                f"without holes ({truth.nan_fraction:.1%} NaN); set map.fill = true")
        truth = truth.upward(by_m=config.faults.truth_altitude_offset_m)
    check_flight_fits(config, navigation, "map.path")
    if truth is not navigation:
        check_flight_fits(config, truth, "map.truth")
    return World(navigation=navigation, truth=truth)


def with_error_field(navigation: MagneticMap, std_nt: float, correlation_m: float,
                     rng: np.random.Generator) -> MagneticMap:
    """The navigation map plus a seeded correlated error field (see :func:`build_world`)."""
    white = rng.standard_normal(navigation.anomaly_nt.shape)
    # Smoothing white noise with a Gaussian of sigma s gives the correlation
    # exp(-d^2 / (4 s^2)); s = L / sqrt(2) makes it exp(-d^2 / (2 L^2)), correlation length L.
    smoothing_m = correlation_m / np.sqrt(2)
    sigma = (smoothing_m / navigation.dy_m, smoothing_m / navigation.dx_m)
    field = ndimage.gaussian_filter(white, sigma=sigma, mode="wrap")
    scale = std_nt / field.std() if field.std() > 0 else 0.0
    history = f"truth = navigation + error field (std {std_nt:g} nT, {correlation_m:g} m)"
    return navigation.replace(anomaly_nt=navigation.anomaly_nt + scale * field,
                              attrs={**navigation.attrs, "history": history})


def lane_frame(config: Config, magnetic_map: MagneticMap) -> tuple[float, float]:
    """West edge and centre northing of the map: where the lanes start and are centred."""
    x0, _, y0, y1 = magnetic_map.extent_m
    return x0, 0.5 * (y0 + y1)


def check_flight_fits(config: Config, magnetic_map: MagneticMap, key: str) -> None:
    """Refuse a map smaller than the flight, naming the config key to change."""
    x0, x1, y0, y1 = magnetic_map.extent_m
    traj = config.trajectory
    flown_s = config.scenario.calibration_s + config.scenario.duration_s
    need_east = traj.start_margin_m + max_along_track_m(traj, flown_s) \
        + EAST_MARGIN_M
    need_north = (config.scenario.n_uavs - 1) * traj.lane_spacing_m + 2 * LATERAL_MARGIN_M
    if need_east > x1 - x0 or need_north > y1 - y0:
        raise CoopnavError(
            f"{key}: the flight needs {need_east / 1e3:.1f} km east by {need_north / 1e3:.1f} km "
            f"north but the map ({magnetic_map.source}) is {(x1 - x0) / 1e3:.1f} km by "
            f"{(y1 - y0) / 1e3:.1f} km; use a larger map or a shorter scenario.duration_s "
            "(or scenario.calibration_s)"
        )
