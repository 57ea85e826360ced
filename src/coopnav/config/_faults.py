"""The faults a scenario injects in flight (docs/faults.md)."""

from __future__ import annotations

from pydantic import Field, model_validator

from coopnav.config._section import Section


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
