"""The world of a trial: navigation and truth maps, and where the lanes lie on them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from coopnav.config import Config, MapConfig
from coopnav.errors import CoopnavError
from coopnav.maps import MagneticMap, default_map, load_map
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

    A map made below the flight altitude is continued up to it; one made above is refused.
    """
    if config.path is None:
        return default_map(altitude_m=config.altitude_m)
    nav = load_map(config.path, projection=config.projection)
    if config.altitude_m < nav.altitude_m:
        raise CoopnavError(
            f"map.altitude_m = {config.altitude_m:g} m is below the map's {nav.altitude_m:g} m "
            f"({config.path}); fly at or above the map altitude"
        )
    return nav.upward(to_m=config.altitude_m) if config.altitude_m > nav.altitude_m else nav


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
        truth = load_map(truth_config.path, projection=config.map.projection)
    else:
        truth = with_error_field(navigation, truth_config.error_std_nt,
                                 truth_config.error_correlation_m, rng)
    if config.faults.truth_altitude_offset_m > 0:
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
