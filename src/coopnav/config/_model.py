"""A whole scenario: the sections together, and the named presets."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from coopnav.config._faults import FaultsConfig
from coopnav.config._filter import FilterConfig
from coopnav.config._scenario import (
    CommsConfig,
    ControllerConfig,
    MapConfig,
    ScenarioConfig,
    SensorsConfig,
    TrajectoryConfig,
    VehicleConfig,
)
from coopnav.config._section import Section, changed_leaves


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
        changed = [key for key, _ in changed_leaves(Config(), self)]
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
#: noise, docs/method.md section 3, and their particle filter: the odometry's biases left to
#: ten times its noise, one noise for every particle, section 4). ``demo``: what
#: ``coopnav run`` flies with no arguments: 4 UAVs for 5 minutes, 2,000 particles
#: (docs/method.md section 4: 2,000 did as well as 10,000), done in well under a minute.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"filter": {"ekf_noise": "authors", "odometry_biases": "none",
                         "process_noise_scale": 10.0, "wide_noise_share": 0.0}},
    "demo": {"scenario": {"n_uavs": 4, "duration_s": 300.0}, "filter": {"particles": 2000}},
}
