"""The sections of the flight: the group, its lanes and vehicles, sensors, radio and map."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from coopnav.config._section import Section

#: Fastest odometry, Hz: the simulation steps at this rate (the paper's is 10 Hz); the
#: ranging and magnetometer rates divide it.
MAX_RATE_HZ = 1000.0


class ScenarioConfig(Section):
    """The group and the flight."""

    n_uavs: int = Field(8, ge=1, le=1024, description="group size (paper baseline 8)")
    duration_s: float = Field(3600.0, gt=0, description="flight time after GNSS loss, s")
    tracked_uav: int = Field(0, ge=0, description="UAV whose error is reported, 0-based")
    calibration_s: float = Field(
        0.0, ge=0, le=86400, description="GNSS-aided flight before GNSS loss, in which the "
        "filters learn the magnetic offsets (filter.offsets = estimated), s; 0: none")


class TrajectoryConfig(Section):
    """Reference lanes and speeds (paper section IV; docs/method.md section 5)."""

    lane_spacing_m: float = Field(1000.0, gt=0, description="distance between parallel lanes")
    start_sigma_m: float = Field(1.0, ge=0, description="Gaussian start-position error per axis")
    start_margin_m: float = Field(5000.0, ge=0, description="start, east of the map's west edge")
    speed_mean_mps: float = Field(50.0, gt=0, description="mean reference speed")
    speed_amplitude_mps: float = Field(10.0, ge=0, description="amplitude of the speed sine")
    speed_frequency_radps: float = Field(
        0.05, ge=0, description="angular frequency of the speed sine; the authors' t/20, rad/s"
    )

    @model_validator(mode="after")
    def _speed_stays_positive(self) -> TrajectoryConfig:
        if self.speed_amplitude_mps >= self.speed_mean_mps:
            raise ValueError("speed_amplitude_mps must be below speed_mean_mps (speed stays > 0)")
        return self


class VehicleConfig(Section):
    """Kinematic bicycle model (Corke, Robotics, Vision and Control, 2017, section 4.1)."""

    wheelbase_m: float = Field(15.0, gt=0, description="wheelbase, the authors' 15 m")
    max_speed_mps: float = Field(100.0, gt=0, description="speed limit")
    max_steer_deg: float = Field(30.0, gt=0, lt=90, description="steering-angle limit")


class ControllerConfig(Section):
    """Line follower on the estimated pose: steer = -kd * cross_track - kh * heading_error."""

    kd_per_m: float = Field(0.0005, ge=0, description="cross-track gain, 1/m (authors' code)")
    kh: float = Field(1.0, ge=0, description="heading-error gain (authors' code)")


class SensorNoise(Section):
    """Noise of one UAV's sensors (paper Table 1 baseline)."""

    sigma_v_mps: float = Field(0.3, ge=0, description="speed white noise")
    sigma_yaw_rate_dps: float = Field(0.005, ge=0, description="yaw-rate white noise, deg/s")
    bias_fraction: float = Field(
        0.1, ge=0, description="turn-on bias sigma as a fraction of the white-noise sigma"
    )
    sigma_range_m: float = Field(1.0, ge=0, description="range white noise")
    sigma_mag_nt: float = Field(10.0, ge=0, description="magnetometer white noise, nT")


class SensorOverride(Section):
    """Per-UAV replacements of some noise values; unset fields keep the group's."""

    sigma_v_mps: float | None = Field(None, ge=0)
    sigma_yaw_rate_dps: float | None = Field(None, ge=0)
    bias_fraction: float | None = Field(None, ge=0)
    sigma_range_m: float | None = Field(None, ge=0)
    sigma_mag_nt: float | None = Field(None, ge=0)


class SensorsConfig(SensorNoise):
    """Rates and noises of odometry, ranging and magnetometer (paper section IV)."""

    odometry_rate_hz: float = Field(10.0, gt=0, le=MAX_RATE_HZ,
                                    description="speed and yaw-rate rate")
    range_rate_hz: float = Field(5.0, gt=0, description="ranging and radio rate")
    mag_rate_hz: float = Field(5.0, gt=0, description="magnetometer rate")
    per_uav: dict[int, SensorOverride] = Field(
        default_factory=dict, description="noise overrides by 0-based UAV index"
    )

    @model_validator(mode="after")
    def _rates_divide(self) -> SensorsConfig:
        for name in ("range_rate_hz", "mag_rate_hz"):
            ratio = self.odometry_rate_hz / getattr(self, name)
            # A tiny rate (5e-324 Hz) makes the ratio infinite, which round() cannot take.
            if not math.isfinite(ratio) or ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(
                    f"{name} must divide odometry_rate_hz ({self.odometry_rate_hz:g} Hz) a whole "
                    "number of times"
                )
        ratio = self.range_rate_hz / self.mag_rate_hz
        if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError("mag_rate_hz must divide range_rate_hz: magnetometer readings "
                             "travel in the radio packets")
        return self

    def for_uav(self, uav: int) -> SensorNoise:
        """The noise values of one UAV, its overrides applied."""
        base = {name: getattr(self, name) for name in SensorNoise.model_fields}
        override = self.per_uav.get(uav)
        if override is not None:
            base.update(override.model_dump(exclude_none=True))
        return SensorNoise(**base)


class CommsConfig(Section):
    """Pairwise communication (paper section III.A)."""

    schedule: Literal["paper", "knodel", "full", "custom"] = "paper"
    matchings: list[list[tuple[int, int]]] | None = Field(
        None, description="for schedule = custom: the cycle of matchings, 0-based pairs"
    )
    loss_probability: float = Field(0.0, ge=0, lt=1, description="per-link, per-step failure")
    silence_timeout_s: float = Field(
        10.0, gt=0, le=1e6, description="a UAV not heard from for this long is taken for lost "
        "and left out of the group for good, s (rounded up to whole radio steps, at least one)")

    @model_validator(mode="after")
    def _custom_needs_matchings(self) -> CommsConfig:
        if (self.schedule == "custom") != (self.matchings is not None):
            raise ValueError("matchings are given exactly when schedule = custom")
        return self


class TruthMapConfig(Section):
    """What the magnetometers sample: the navigation map, another map, or the map plus error."""

    kind: Literal["navigation", "file", "error-field"] = "navigation"
    path: Path | None = Field(None, description="for kind = file: the truth map file")
    error_std_nt: float = Field(0.0, ge=0, description="for kind = error-field: error std")
    error_correlation_m: float = Field(
        2000.0, gt=0, description="for kind = error-field: Gaussian correlation length"
    )

    @model_validator(mode="after")
    def _kind_has_what_it_needs(self) -> TruthMapConfig:
        if (self.kind == "file") != (self.path is not None):
            raise ValueError("path is given exactly when kind = file")
        return self


class MapConfig(Section):
    """The navigation map and the truth the sensors sample."""

    path: Path | None = Field(None, description="map file; none: the synthetic default map")
    altitude_m: float = Field(305.0, ge=0, description="flight altitude above ground")
    projection: Literal["tmerc", "utm"] = "tmerc"
    error_std_nt: float = Field(
        0.0, ge=0, le=1e5, description="std of the navigation map's error, as its maker "
        "states it, nT; with filter.offsets = estimated a state per UAV (docs/method.md section 9)")
    error_correlation_m: float = Field(
        2000.0, gt=0, description="correlation length of the navigation map's error, m")
    grid_altitude_m: float | None = Field(
        None, ge=0, le=1e5, description="altitude above ground the map file's grid was made "
        "at, m, for a file that gives none (GXF, GeoTIFF, XYZ; a truth file too); none: the "
        "file's own")
    fill: bool = Field(
        False, description="fill the map's NaN holes before flying (MagneticMap.fill_nan); "
        "false: fly them as they are, a reading over a hole carries no information")
    truth: TruthMapConfig = Field(default_factory=TruthMapConfig)
