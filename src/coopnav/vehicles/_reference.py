"""Reference lanes and speeds (paper section IV; docs/method.md section 5)."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coopnav.config import TrajectoryConfig


@dataclass(frozen=True)
class ReferenceLanes:
    """Straight west-to-east lanes, one per UAV, and each UAV's reference speed.

    Attributes
    ----------
    start_xy_m
        ``(N, 2)`` nominal start of every lane in the map frame (the pose known at GNSS loss).
    speed_phase_rad
        ``(N,)`` phase phi of each UAV's speed sine.
    """

    start_xy_m: NDArray[np.float64]
    speed_phase_rad: NDArray[np.float64]
    speed_mean_mps: float
    speed_amplitude_mps: float
    speed_frequency_radps: float

    @property
    def lane_y_m(self) -> NDArray[np.float64]:
        """Northing of every lane."""
        return self.start_xy_m[:, 1]

    def speed_mps(self, t_s: float) -> NDArray[np.float64]:
        """Reference speeds at time ``t_s``: mean + amplitude sin(frequency t + phi)."""
        return np.asarray(self.speed_mean_mps + self.speed_amplitude_mps * np.sin(
            self.speed_frequency_radps * t_s + self.speed_phase_rad))


def max_along_track_m(config: TrajectoryConfig, duration_s: float) -> float:
    """The longest distance a reference speed profile covers in ``duration_s``.

    The integral of mean + A sin(w t + phi) is mean T plus at most 2 A / w whatever phi
    (A T when w = 0).
    """
    swing = config.speed_amplitude_mps * (
        2.0 / config.speed_frequency_radps if config.speed_frequency_radps > 0 else duration_s)
    return config.speed_mean_mps * duration_s + min(swing, config.speed_amplitude_mps * duration_s)


def make_lanes(config: TrajectoryConfig, n_uavs: int, west_m: float, centre_y_m: float,
               rng: np.random.Generator) -> ReferenceLanes:
    """Lanes ``lane_spacing_m`` apart, centred on ``centre_y_m``, starting ``start_margin_m``
    east of ``west_m``; speed phases drawn uniformly in [0, 2 pi) from ``rng``."""
    offsets = (np.arange(n_uavs) - (n_uavs - 1) / 2.0) * config.lane_spacing_m
    start = np.column_stack([np.full(n_uavs, west_m + config.start_margin_m),
                             centre_y_m + offsets])
    return ReferenceLanes(
        start_xy_m=start,
        speed_phase_rad=rng.uniform(0.0, 2.0 * np.pi, n_uavs),
        speed_mean_mps=config.speed_mean_mps,
        speed_amplitude_mps=config.speed_amplitude_mps,
        speed_frequency_radps=config.speed_frequency_radps,
    )
