"""Scenario configuration: pydantic models of a whole scenario, presets, files and overrides.

Every quantity carries its unit in its name. Values default to the paper's baseline
(Yang et al., 2020, section IV and Table 1; the values it leaves open are settled in
docs/method.md section 5) but for the CRL EKF's noise model: the default is a consistent
filter, the ``paper`` preset the authors' tuning (their Table 3 distance errors come from it).
"""

from __future__ import annotations

import difflib
import math
import re
import reprlib
import tomllib
import typing
from pathlib import Path
from typing import Any, Literal, Self

import tomli_w
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from coopnav.errors import ConfigError, CoopnavError


class Section(BaseModel):
    """A config section: unknown keys, wrong types and NaN are refused; values are frozen.

    Building one with a bad value raises :class:`coopnav.errors.ConfigError`, one line naming
    the dotted key and the problem, not pydantic's ``ValidationError``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as err:
            raise config_error(err, type(self)) from None

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any) -> Self:
        """Validate a mapping; a bad value raises :class:`coopnav.errors.ConfigError`."""
        try:
            return super().model_validate(obj, **kwargs)
        except ValidationError as err:
            raise config_error(err, cls) from None

    def __repr__(self) -> str:
        try:
            default = type(self)()
        except ConfigError:  # a section with required fields: every value is news
            return super().__repr__()
        changed = _changed(default, self)
        shown = ", ".join(f"{key}={reprlib.repr(value)}" for key, value in changed[:4])
        more = f", ... {len(changed) - 4} more" if len(changed) > 4 else ""
        return f"{type(self).__name__}({shown or 'defaults'}{more})"

    def __str__(self) -> str:
        return repr(self)

    @field_validator("*", mode="before")
    @classmethod
    def _no_boolean_as_number(cls, value: object, info: ValidationInfo) -> object:
        # pydantic's lax mode reads true as 1: `--set scenario.n_uavs=true` would fly one UAV.
        if isinstance(value, bool) and info.field_name is not None \
                and cls.model_fields[info.field_name].annotation is not bool:
            raise ValueError("expected a number or a name, not true/false")
        return value


#: Fastest odometry, Hz: the simulation steps at this rate (the paper's is 10 Hz); the
#: ranging and magnetometer rates divide it.
MAX_RATE_HZ = 1000.0
#: Most particles per filter: 100 times the paper's 10,000, a few GB over a group of eight.
MAX_PARTICLES = 1_000_000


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


def filter_choices(key: str) -> tuple[str, ...]:
    """The names ``filter.<key>`` accepts (``resampling``, ``likelihood``, ``backend``): the
    keys of the estimators' registries, the one place each choice is listed."""
    # Imported here: the estimators import the config.
    from coopnav.estimation.backends import BACKENDS
    from coopnav.estimation.likelihoods import LIKELIHOODS
    from coopnav.estimation.resampling import RESAMPLERS

    registries: dict[str, dict[str, Any]] = {
        "resampling": RESAMPLERS, "likelihood": LIKELIHOODS, "backend": BACKENDS}
    return tuple(registries[key])


def _list_choices(schema: dict[str, Any], key: str) -> None:
    schema["enum"] = list(filter_choices(key))


class FilterConfig(Section):
    """Settings of the cooperative filters (CRL EKF and CML particle filter; docs/method.md
    section 4).

    The tuning the paper leaves open is explicit here, never hidden in code; the defaults and
    the measurements behind them are documented in docs/tuning.md.
    """

    particles: int = Field(10000, ge=1, le=MAX_PARTICLES,
                           description="particles per filter (paper: 10,000)")
    mode: Literal["per-vehicle", "tracked"] = Field(
        "per-vehicle", description="per-vehicle: every UAV runs its filters (the paper); "
        "tracked: only the tracked UAV does, the others are placed by relative positions"
    )
    likelihood_sigma_scale: float = Field(
        1.0, gt=0, description="likelihood sigma as a multiple of sensors.sigma_mag_nt"
    )
    process_noise_scale: float = Field(
        10.0, gt=0, description="particle propagation noise as a multiple of the odometry noise"
    )
    gamma_sigma_deg: float | None = Field(
        None, ge=0, description="random-walk sigma of the group rotation gamma per radio "
        "step; none: from the growth of the EKF's rotation variance (docs/method.md section 4)"
    )
    gamma_walk: Literal["ekf", "error"] = Field(
        "error", description="with gamma_sigma_deg none: gamma's walk from the growth of the "
        "rotation variance of the EKF's own covariance (ekf) or of a covariance analysis of "
        "its actual error, the odometry's turn-on biases included (error; docs/method.md "
        "section 4)"
    )
    resampling: str = Field(
        "systematic", description="resampling scheme (coopnav.estimation.resampling)",
        json_schema_extra=lambda schema: _list_choices(schema, "resampling"),
    )
    resample_threshold: float = Field(
        0.5, gt=0, le=1, description="resample when ESS < threshold * particles"
    )
    jitter_m: float = Field(0.0, ge=0, description="position jitter after resampling")
    ekf_noise: Literal["authors", "consistent"] = Field(
        "consistent", description="CRL EKF noise model: the authors' Q and R (reproduce the "
        "paper's distance errors) or the sensors' own noise (a consistent filter)"
    )
    ekf_process_noise_scale: float = Field(
        1.0, gt=0, description="with ekf_noise = consistent: EKF odometry noise as a multiple "
        "of the sensors' sigmas"
    )
    initial_sigma_heading_deg: float = Field(
        0.1, ge=0, description="heading uncertainty at GNSS loss"
    )
    range_gate_probability: float | None = Field(
        None, gt=0, lt=1, description="EKF innovation gate: a range beyond this chi-square "
        "(1 dof) quantile is rejected; none: every range is used (the paper)"
    )
    likelihood: str = Field(
        "gaussian", description="magnetic likelihood of the particle filter: gaussian (the "
        "paper) or the heavy-tailed student-t (robust to outliers and map error); "
        "coopnav.estimation.likelihoods",
        json_schema_extra=lambda schema: _list_choices(schema, "likelihood"),
    )
    likelihood_dof: float = Field(
        4.0, gt=0, description="with likelihood = student-t: its degrees of freedom"
    )
    backend: str = Field(
        "numba", description="where the particle filter's loops run: numba (compiled) or "
        "numpy (the same numbers within 1e-9, slower; for trying a model out)",
        json_schema_extra=lambda schema: _list_choices(schema, "backend"),
    )
    offsets: Literal["none", "estimated"] = Field(
        "none", description="magnetic offsets of the readings (magnetometer bias and drift, "
        "map error): none (the paper) or estimated per UAV in the particle filter, "
        "Rao-Blackwellized (docs/method.md section 9)")
    offset_sigma_nt: float = Field(
        30.0, ge=0, le=1e5, description="with offsets = estimated: prior std of each UAV's "
        "own magnetometer offset, nT")
    offset_common_sigma_nt: float = Field(
        30.0, ge=0, le=1e5, description="with offsets = estimated: prior std of the group's "
        "common offset (the map's level), nT")
    offset_walk_nt: float = Field(
        0.005, ge=0, le=1e3, description="with offsets = estimated: random-walk density of "
        "each UAV's own offset (drift), nT/sqrt(s)")
    offset_drift_ntps: float = Field(
        0.01, ge=0, le=1e3, description="with offsets = estimated: prior std of the group's "
        "common drift rate, nT/s; 0: no drift state")
    offset_map_fraction: float = Field(
        1.0, gt=0, le=10, description="with offsets = estimated: the map part's std as a "
        "fraction of map.error_std_nt (docs/tuning.md)")
    offset_map_model: Literal["fogm", "gm2"] = Field(
        "fogm", description="with offsets = estimated and map.error_std_nt > 0: the map "
        "error's process along a track, first-order (fogm) or second-order (gm2) Gauss-Markov "
        "(docs/method.md section 9)")
    offset_common_walk_nt: float = Field(
        0.005, ge=0, le=1e3, description="with offsets = estimated: random-walk density of "
        "the common offset, nT/sqrt(s)")

    @field_validator("resampling", "likelihood", "backend")
    @classmethod
    def _known_choice(cls, value: str, info: ValidationInfo) -> str:
        choices = filter_choices(str(info.field_name))
        if value not in choices:
            raise ValueError(f"choose one of {', '.join(choices)}")
        return value

    @model_validator(mode="after")
    def _offsets_need_gaussian(self) -> FilterConfig:
        if self.offsets == "estimated" and self.likelihood != "gaussian":
            raise ValueError("offsets = estimated needs likelihood = gaussian (the offsets' "
                             f"Kalman part is Gaussian), not {self.likelihood!r}")
        return self


class RangeOutliers(Section):
    """Heavy-tailed range outliers: with probability ``rate`` a range gains an error of
    ``sigma_m`` times a Student-t draw of ``dof`` degrees of freedom."""

    rate: float = Field(0.0, ge=0, le=1, description="outlier probability per range")
    sigma_m: float = Field(50.0, ge=0, description="scale of an outlier's error, m")
    dof: float = Field(3.0, gt=0, description="Student-t degrees of freedom of the error")
    uavs: list[int] = Field(default_factory=list,
                            description="radios that produce them (either partner); empty: all")


class MagneticOutliers(Section):
    """Magnetometer outliers: with probability ``rate`` a reading gains an error of
    ``sigma_nt`` times a Student-t draw of ``dof`` degrees of freedom."""

    rate: float = Field(0.0, ge=0, le=1, description="outlier probability per reading")
    sigma_nt: float = Field(500.0, ge=0, description="scale of an outlier's error, nT")
    dof: float = Field(3.0, gt=0, description="Student-t degrees of freedom of the error")
    uavs: list[int] = Field(default_factory=list, description="magnetometers hit; empty: all")


class MagneticDropouts(Section):
    """Missing magnetometer readings: each is NaN with probability ``rate``."""

    rate: float = Field(0.0, ge=0, le=1, description="dropout probability per reading")
    uavs: list[int] = Field(default_factory=list, description="magnetometers hit; empty: all")


class RangeBias(Section):
    """A biased ranging radio: every range with one of ``uavs`` is off by ``bias_m``."""

    bias_m: float = Field(0.0, description="constant range error, m")
    uavs: list[int] = Field(default_factory=list, description="biased radios; empty: all")


class MagneticBias(Section):
    """A magnetometer error growing in time: ``bias_nt + u + drift_ntps * t`` (t from GNSS
    loss, ``u`` uniform in [0, ``random_nt``], drawn per magnetometer)."""

    bias_nt: float = Field(0.0, description="constant error, nT")
    random_nt: float = Field(
        0.0, ge=0, description="each magnetometer's constant error gains a draw uniform in "
        "[0, random_nt], nT")
    drift_ntps: float = Field(0.0, description="drift, nT/s")
    uavs: list[int] = Field(default_factory=list, description="magnetometers hit; empty: all")


class LinkOutage(Section):
    """A window in which the pairs among ``uavs`` can neither exchange nor range."""

    uavs: list[int] = Field(min_length=2, description="the UAVs cut off from each other")
    start_s: float = Field(ge=0, description="start, s from GNSS loss")
    end_s: float = Field(gt=0, description="end, s from GNSS loss")

    @model_validator(mode="after")
    def _window_is_ordered(self) -> LinkOutage:
        if self.end_s <= self.start_s:
            raise ValueError("end_s must be after start_s")
        return self


class UavLoss(Section):
    """A UAV lost in flight: from ``time_s`` on it neither sends nor ranges, and stops."""

    uav: int = Field(ge=0, description="the UAV lost, 0-based")
    time_s: float = Field(ge=0, description="when, s from GNSS loss")


class InitialError(Section):
    """Error of the group's pose at GNSS loss: the estimators start off by this."""

    offset_m: tuple[float, float] = Field((0.0, 0.0), description="group offset x, y, m")
    heading_deg: float = Field(0.0, description="heading error of every UAV, deg")


class FaultsConfig(Section):
    """Faults injected in flight (issue 8); all off by default, so the paper runs as it was.

    Sensor faults act where the readings are made: every estimator and the dead-reckoning
    baseline see the faulty readings, the truth is untouched.
    """

    range_outliers: RangeOutliers = Field(default_factory=RangeOutliers)
    range_bias: RangeBias = Field(default_factory=RangeBias)
    mag_outliers: MagneticOutliers = Field(default_factory=MagneticOutliers)
    mag_dropouts: MagneticDropouts = Field(default_factory=MagneticDropouts)
    mag_bias: MagneticBias = Field(default_factory=MagneticBias)
    link_outages: list[LinkOutage] = Field(default_factory=list,
                                           description="windows of failed links")
    uav_loss: list[UavLoss] = Field(default_factory=list, description="UAVs lost in flight")
    initial_error: InitialError = Field(default_factory=InitialError)
    truth_altitude_offset_m: float = Field(
        0.0, ge=0, description="truth flown this much above the navigation map's altitude "
        "(the truth is the map continued upward), m")

    def named_uavs(self) -> list[tuple[str, list[int]]]:
        """``(dotted key, UAV list)`` of every fault that names UAVs."""
        named = [(f"faults.{name}.uavs", getattr(self, name).uavs)
                 for name in ("range_outliers", "range_bias", "mag_outliers", "mag_dropouts",
                              "mag_bias")]
        named += [("faults.link_outages", outage.uavs) for outage in self.link_outages]
        named += [("faults.uav_loss", [loss.uav]) for loss in self.uav_loss]
        return named


class OutputConfig(Section):
    """What a run writes besides summary.json."""

    timeseries: bool = Field(True, description="write timeseries.nc")
    plots: bool = Field(True, description="write PNG plots")
    particle_snapshots: int = Field(
        6, ge=0, le=1000, description="particle clouds of the tracked UAV kept for plots"
    )
    animate: bool = Field(False, description="write flight.gif (needs particle_snapshots)")
    bound: bool = Field(True, description="compute every trial's accuracy bound, the group's "
                        "posterior Cramer-Rao bound (docs/method.md section 10)")


class Config(Section):
    """A whole scenario; the defaults are the paper's baseline."""

    scenario: ScenarioConfig = Field(default_factory=ScenarioConfig)
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    sensors: SensorsConfig = Field(default_factory=SensorsConfig)
    comms: CommsConfig = Field(default_factory=CommsConfig)
    map: MapConfig = Field(default_factory=MapConfig)
    filter: FilterConfig = Field(default_factory=FilterConfig)
    estimator: Literal["cooperative", "dead-reckoning"] = Field(
        "cooperative", description="cooperative (CRL + CML, the paper) or dead-reckoning"
    )
    output: OutputConfig = Field(default_factory=OutputConfig)
    faults: FaultsConfig = Field(default_factory=FaultsConfig)

    def __repr__(self) -> str:
        path = self.map.path.name if self.map.path is not None else "synthetic"
        head = (f"n_uavs={self.scenario.n_uavs}, duration_s={self.scenario.duration_s:g}, "
                f"estimator={self.estimator}, particles={self.filter.particles}, map={path}")
        changed = [key for key, _ in _changed(Config(), self)]
        if not changed:
            return f"Config({head}; the defaults elsewhere)"
        named = ", ".join(changed[:3]) + (", ..." if len(changed) > 3 else "")
        keys = "key differs" if len(changed) == 1 else "keys differ"
        return f"Config({head}; {len(changed)} {keys} from the defaults: {named})"

    @model_validator(mode="after")
    def _indices_in_group(self) -> Config:
        n = self.scenario.n_uavs
        if self.scenario.tracked_uav >= n:
            raise ValueError(f"scenario.tracked_uav = {self.scenario.tracked_uav} is not a UAV "
                             f"of a group of {n} (0-based)")
        bad = [k for k in self.sensors.per_uav if not 0 <= k < n]
        if bad:
            raise ValueError(f"sensors.per_uav names UAV {bad[0]}, not in a group of {n}")
        for key, uavs in self.faults.named_uavs():
            bad = [k for k in uavs if not 0 <= k < n]
            if bad:
                raise ValueError(f"{key} names UAV {bad[0]}, not in a group of {n}")
        lost = [loss.uav for loss in self.faults.uav_loss]
        if len(set(lost)) < len(lost):
            raise ValueError("faults.uav_loss names a UAV twice; a UAV is lost once")
        if self.scenario.tracked_uav in lost:
            raise ValueError(f"faults.uav_loss names the tracked UAV {self.scenario.tracked_uav}"
                             ", whose errors the results report; lose another UAV or set "
                             "scenario.tracked_uav")
        return self


#: Named starting points. ``paper``: the paper's baseline (the defaults with the authors' EKF
#: noise, docs/method.md section 3). ``demo``: what
#: ``coopnav run`` flies with no arguments: 4 UAVs for 5 minutes, 2,000 particles
#: (docs/method.md section 4: 2,000 did as well as 10,000), done in well under a minute.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"filter": {"ekf_noise": "authors"}},
    "demo": {"scenario": {"n_uavs": 4, "duration_s": 300.0}, "filter": {"particles": 2000}},
}


def resolve_config(
    path: str | Path | None = None, preset: str | None = None, overrides: list[str] | None = None
) -> Config:
    """Build a validated config: a preset or a TOML/YAML file, then ``KEY=VALUE`` overrides.

    Raises
    ------
    CoopnavError
        One line naming the source (the file and line, or ``--set``), the key and the
        problem; also when both a file and a preset are given.
    """
    if preset is not None and preset not in PRESETS:
        raise CoopnavError(f"--preset {preset!r} unknown; presets: {', '.join(PRESETS)}")
    if path is not None and preset is not None:
        values = ", ".join(f"{key} = {value!r}" for key, value in _leaves(PRESETS[preset]).items())
        raise CoopnavError(
            f"--config {path} and --preset {preset} both given: use one, or put the preset's "
            f"values in the file ({preset}: {values or 'the defaults'})")
    data: dict[str, Any] = {}
    key_lines: dict[str, int] = {}
    if preset is not None:
        data = _merged(data, PRESETS[preset])
    if path is not None:
        text = _config_text(Path(path))
        data = _merged(data, _parse_config(Path(path), text))
        key_lines = config_key_lines(Path(path), text)
    set_keys = []
    for item in overrides or []:
        key, value = parse_override(item)
        set_dotted(data, key, value)
        set_keys.append(key)
    try:
        return validate_config(data, where=str(path) if path else "config")
    except ConfigError as err:
        raise err.at(_located(err, str(path) if path else "config", key_lines, set_keys)) \
            from None


def _located(err: ConfigError, where: str, key_lines: dict[str, int], set_keys: list[str]
             ) -> str:
    """Where a bad key came from: the last ``--set`` of it, else its line in the file."""
    for key in reversed(set_keys):
        if err.key == key or err.key.startswith(f"{key}.") or key.startswith(f"{err.key}."):
            return "--set"
    parts = err.key.split(".")
    for end in range(len(parts), 0, -1):
        line = key_lines.get(".".join(parts[:end]))
        if line is not None:
            return f"{where} line {line}"
    return where


def read_config_file(path: Path) -> dict[str, Any]:
    """The raw mapping of a TOML (``.toml``) or YAML (``.yaml``/``.yml``) config file."""
    return _parse_config(path, _config_text(path))


def _config_text(path: Path) -> str:
    if not path.is_file():
        raise CoopnavError(f"{path}: config file not found")
    if path.suffix.lower() not in (".toml", ".yaml", ".yml"):
        raise CoopnavError(f"{path}: config files are .toml, .yaml or .yml")
    return path.read_text(encoding="utf-8", errors="replace")


def _parse_config(path: Path, text: str) -> dict[str, Any]:
    try:
        toml = path.suffix.lower() == ".toml"
        data = tomllib.loads(text) if toml else yaml.safe_load(text) or {}
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as err:
        first = str(err).strip().splitlines()[0]
        raise CoopnavError(f"{path}: not valid {path.suffix[1:].upper()}: {first}") from err
    if not isinstance(data, dict):
        raise CoopnavError(f"{path}: the config must be a mapping of sections")
    return data


#: A table header, ``[a.b]`` or ``[[a.b]]``, alone on its line (a line of a multi-line array
#: such as ``[[0, 1], [2, 3]],`` is none), and a ``key =`` line.
_TOML_TABLE = re.compile(r"^\s*(\[\[?)\s*([\w\-\"'. ]+?)\s*\]\]?\s*(#.*)?$")
_TOML_KEY = re.compile(r"^\s*([\w\-\"'. ]+?)\s*=")


def config_key_lines(path: Path, text: str) -> dict[str, int]:
    """The 1-based line of every dotted key of a valid TOML or YAML config text (an array's
    entries numbered from 0, as pydantic locates them). TOML keys are found by scanning the
    lines (``tomllib`` keeps no positions), YAML keys from the composed nodes."""
    if path.suffix.lower() != ".toml":
        return _yaml_key_lines(yaml.compose(text, Loader=yaml.SafeLoader))
    lines: dict[str, int] = {}
    table: list[str] = []
    entries: dict[str, int] = {}
    for number, line in enumerate(text.splitlines(), 1):
        header = _TOML_TABLE.match(line)
        if header:
            table = _toml_parts(header.group(2))
            if header.group(1) == "[[":
                name = ".".join(table)
                entries[name] = entries.get(name, -1) + 1
                table = [*table, str(entries[name])]
            lines.setdefault(".".join(table), number)
            continue
        key = _TOML_KEY.match(line)
        if key:
            lines.setdefault(".".join([*table, *_toml_parts(key.group(1))]), number)
    return lines


def _toml_parts(dotted: str) -> list[str]:
    return [part.strip().strip("\"'") for part in dotted.split(".")]


def _yaml_key_lines(node: yaml.Node | None, prefix: str = "") -> dict[str, int]:
    lines: dict[str, int] = {}
    children: list[tuple[str, yaml.Node, yaml.Node]] = []
    if isinstance(node, yaml.MappingNode):
        children = [(str(key.value), key, value) for key, value in node.value]
    elif isinstance(node, yaml.SequenceNode):
        children = [(str(i), item, item) for i, item in enumerate(node.value)]
    for name, marked, value in children:
        lines.setdefault(f"{prefix}{name}", marked.start_mark.line + 1)
        for key, line in _yaml_key_lines(value, f"{prefix}{name}.").items():
            lines.setdefault(key, line)
    return lines


def parse_override(item: str) -> tuple[str, Any]:
    """Split ``KEY=VALUE``; the value is read as a TOML value, or else kept as a string."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise CoopnavError(f"--set {item!r}: expected KEY=VALUE, e.g. scenario.n_uavs=4")
    try:
        return key, tomllib.loads(f"value = {text.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        return key, text.strip()


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``key = "a.b.c"``, refusing keys the config lacks."""
    parts = key.split(".")
    model: type[BaseModel] | None = Config
    node = data
    for depth, part in enumerate(parts):
        fields = model.model_fields if model is not None else {}
        if model is not None and part not in fields:
            hint = _did_you_mean(parts[:depth], part, list(fields))
            raise CoopnavError(f"--set {key}: unknown key {'.'.join(parts[: depth + 1])!r}; "
                               f"{hint + ' ' if hint else ''}known here: {', '.join(fields)}")
        if depth == len(parts) - 1:
            node[part] = value
            return
        annotation = fields[part].annotation if model is not None else None
        model = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) \
            else None
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise CoopnavError(f"--set {key}: {'.'.join(parts[: depth + 1])} is not a section")
        node = child


def validate_config(data: dict[str, Any], where: str = "config") -> Config:
    """Validate a raw mapping; the first problem becomes one line naming its dotted key.

    Raises
    ------
    ConfigError
        ``"{where}: {key}: {problem}"``; a :class:`coopnav.errors.CoopnavError`.
    """
    try:
        return Config.model_validate(data)
    except ConfigError as err:
        raise err.at(where) from None


#: The key of an error of the whole config, not of one key.
TOP_LEVEL = "(top level)"
UNKNOWN_KEY = "unknown key"


def config_error(err: ValidationError, model: type[BaseModel]) -> ConfigError:
    """pydantic's first error as one line: the dotted key and the problem, with the nearest
    known keys for an unknown one."""
    first = err.errors()[0]
    loc = [str(p) for p in first["loc"]]
    inner = first.get("ctx", {}).get("error")
    if isinstance(inner, ConfigError):
        # A section's own __init__ (pydantic calls it for nested sections) failed: its key is
        # relative to the section.
        key = ".".join([*loc, *([] if inner.key == TOP_LEVEL else [inner.key])]) or TOP_LEVEL
        if inner.problem.startswith(UNKNOWN_KEY):
            return ConfigError(model.__name__, key, _unknown_key(key.split("."), model))
        return ConfigError(model.__name__, key, inner.problem)
    message = first["msg"].removeprefix("Value error, ")
    # A section's own check is located at the section; its message starts with the key.
    named = [*loc, *message.split(" ", 1)[0].split(".")]
    if first["type"] == "value_error" and _is_key(named, model):
        loc = named
    key = ".".join(loc) or TOP_LEVEL
    if first["type"] == "extra_forbidden":
        return ConfigError(model.__name__, key, _unknown_key(loc, model))
    got = f" (got {first['input']!r})" if "input" in first and first["type"] != "missing" \
        and not isinstance(first["input"], dict) else ""
    return ConfigError(model.__name__, key, f"{message}{got}")


def _unknown_key(parts: list[str], model: type[BaseModel]) -> str:
    """The problem of an unknown key: the nearest known keys, else all of its section's."""
    known = _section_fields(parts[:-1], model)
    hint = _did_you_mean(parts[:-1], parts[-1], known) or f"known here: {', '.join(known)}"
    return f"{UNKNOWN_KEY}; {hint}"


def _did_you_mean(section: list[str], name: str, known: list[str]) -> str:
    """``"did you mean a.b or a.c?"`` for the known keys nearest ``name``, else ``""``."""
    near = difflib.get_close_matches(name, known, n=2)
    if not near:
        return ""
    return f"did you mean {' or '.join('.'.join([*section, n]) for n in near)}?"


def _section_fields(parts: list[str], model: type[BaseModel]) -> list[str]:
    """The keys of the section at ``parts`` (list and dict entries stepped over)."""
    current: type[BaseModel] | None = model
    entry = False
    for part in parts:
        if entry:
            entry = False
            continue
        if current is None or part not in current.model_fields:
            return []
        current, entry = _inner_model(current.model_fields[part].annotation)
    return list(current.model_fields) if current is not None else []


def _inner_model(annotation: Any) -> tuple[type[BaseModel] | None, bool]:
    """The section type a field holds, and whether it holds it in a list or dict."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation, False
    origin = typing.get_origin(annotation)
    for arg in typing.get_args(annotation):
        inner, contained = _inner_model(arg)
        if inner is not None:
            return inner, contained or origin in (list, dict, tuple)
    return None, False


def _is_key(parts: list[str], root: type[BaseModel] = Config) -> bool:
    """Whether ``parts`` is the dotted path of a field of ``root``."""
    model: type[BaseModel] | None = root
    for part in parts:
        if model is None or part not in model.model_fields:
            return False
        annotation = model.model_fields[part].annotation
        model = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) \
            else None
    return True


def config_to_toml(config: Config) -> str:
    """The resolved config as TOML, the file written next to every result."""
    return tomli_w.dumps(config.model_dump(mode="json", exclude_none=True))


def _merged(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """A new mapping: ``extra`` over ``base``, sections copied, so that ``set_dotted`` on the
    result never writes into a preset."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict):
            out[key] = _merged(out[key] if isinstance(out.get(key), dict) else {}, value)
        else:
            out[key] = value
    return out



def _changed(default: BaseModel, model: BaseModel) -> list[tuple[str, Any]]:
    """``(dotted key, value)`` of every leaf of ``model`` that differs from ``default``."""
    before = _leaves(default.model_dump(mode="json"))
    return [(key, value) for key, value in _leaves(model.model_dump(mode="json")).items()
            if before.get(key, object()) != value]


def _leaves(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(_leaves(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out
