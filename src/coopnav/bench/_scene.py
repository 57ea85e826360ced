"""The synthetic inputs of the in-process measurements: a group on the default map, a
filter-like particle cloud about it and the group's readings, all from fixed seeds."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopnav.config import resolve_config
from coopnav.maps import MagneticMap, default_map

#: Seed of every random draw of the in-process measurements.
SEED = 0
#: The paper's baseline, whose flight values (lane spacing, speed, sensor sigmas) the scenes use.
PAPER = resolve_config(None, "paper")
#: Per-axis spread of the particle cloud, m: about a filter's in flight (the prototype's
#: lone-UAV error is 34 m, docs/method.md section 4), not uniform over the map.
CLOUD_SIGMA_XY_M = 30.0
#: Spread of the cloud's group rotation gamma, rad.
CLOUD_SIGMA_GAMMA_RAD = 1e-3


@dataclass(frozen=True)
class GroupScene:
    """``N`` UAVs on parallel lanes in the middle of the default map at the paper's altitude.

    Attributes
    ----------
    magnetic_map
        The default synthetic map at ``map.altitude_m`` (305 m).
    origin_xy_m
        ``(2,)`` true position of UAV 0 (the one whose filter is measured), m.
    rel_xy_m
        ``(N, 2)`` positions of the UAVs relative to UAV 0: ``(0, lane spacing * j)``, m.
    """

    magnetic_map: MagneticMap
    origin_xy_m: NDArray[np.float64]
    rel_xy_m: NDArray[np.float64]

    @classmethod
    def on_default_map(cls, n_uavs: int) -> GroupScene:
        """The group of ``n_uavs`` centred on the middle of the default map."""
        magnetic_map = default_map(PAPER.map.altitude_m)
        spacing = PAPER.trajectory.lane_spacing_m
        rel = np.column_stack([np.zeros(n_uavs), spacing * np.arange(n_uavs)])
        middle = np.array([np.mean(magnetic_map.x_m[[0, -1]]), np.mean(magnetic_map.y_m[[0, -1]])])
        return cls(magnetic_map, middle - rel.mean(axis=0), rel)

    @property
    def n_uavs(self) -> int:
        """Group size ``N``."""
        return self.rel_xy_m.shape[0]

    def readings(self, rng: np.random.Generator, east_m: float = 0.0) -> NDArray[np.float64]:
        """``(N,)`` magnetometer readings, nT: the map at the UAVs, moved ``east_m`` east, plus
        the paper's magnetometer noise (``sensors.sigma_mag_nt``)."""
        xy = self.origin_xy_m + self.rel_xy_m + np.array([east_m, 0.0])
        exact = self.magnetic_map.interpolate(xy[:, 0], xy[:, 1])
        return np.asarray(exact + PAPER.sensors.sigma_mag_nt * rng.standard_normal(self.n_uavs))

    def cloud(self, rng: np.random.Generator, n_particles: int) -> tuple[NDArray[np.float64], ...]:
        """``(x, y, gamma)`` of ``n_particles`` Gaussian about UAV 0's true position, gamma 0."""
        x = self.origin_xy_m[0] + CLOUD_SIGMA_XY_M * rng.standard_normal(n_particles)
        y = self.origin_xy_m[1] + CLOUD_SIGMA_XY_M * rng.standard_normal(n_particles)
        gamma = CLOUD_SIGMA_GAMMA_RAD * rng.standard_normal(n_particles)
        return x, y, gamma


def radio_step_s() -> float:
    """Time between two radio steps (one filter step), s: ``1 / sensors.range_rate_hz``."""
    return 1.0 / PAPER.sensors.range_rate_hz


def odometry_samples() -> tuple[float, int]:
    """Odometry sample time (s) and samples per radio step of the paper's sensors."""
    sensors = PAPER.sensors
    return 1.0 / sensors.odometry_rate_hz, round(sensors.odometry_rate_hz / sensors.range_rate_hz)


def odometry_sigmas() -> tuple[float, float]:
    """The paper's odometry noise: speed (m/s) and yaw rate (rad/s)."""
    sensors = PAPER.sensors
    return sensors.sigma_v_mps, math.radians(sensors.sigma_yaw_rate_dps)
