"""Sensor models: odometry (speed, yaw rate), pairwise range, magnetometer (paper section IV)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from coopnav.config import FaultsConfig, SensorsConfig
from coopnav.maps import MagneticMap


class NoiseLevels(NamedTuple):
    """Every UAV's noise levels, ``(N,)`` each, its overrides applied: speed (m/s) and
    yaw-rate (rad/s) white noise, the std of the turn-on biases' prior (``bias_fraction``
    times the white noise), range (m) and magnetometer (nT) white noise."""

    sigma_v_mps: NDArray[np.float64]
    sigma_yaw_rate_rps: NDArray[np.float64]
    bias_v_sigma_mps: NDArray[np.float64]
    bias_yaw_rate_sigma_rps: NDArray[np.float64]
    sigma_range_m: NDArray[np.float64]
    sigma_mag_nt: NDArray[np.float64]


def noise_levels(config: SensorsConfig, n_uavs: int) -> NoiseLevels:
    """The noise levels of ``config`` for a group of ``n_uavs`` (:class:`NoiseLevels`)."""
    uavs = [config.for_uav(i) for i in range(n_uavs)]
    sigma_v = np.array([u.sigma_v_mps for u in uavs], dtype=np.float64)
    sigma_w = np.deg2rad([u.sigma_yaw_rate_dps for u in uavs])
    fraction = np.array([u.bias_fraction for u in uavs], dtype=np.float64)
    return NoiseLevels(sigma_v, sigma_w, fraction * sigma_v, fraction * sigma_w,
                       np.array([u.sigma_range_m for u in uavs], dtype=np.float64),
                       np.array([u.sigma_mag_nt for u in uavs], dtype=np.float64))


@dataclass(frozen=True)
class SensorModel:
    """Per-UAV noise levels and the turn-on biases drawn for one trial (all ``(N,)``).

    Speeds in m/s, yaw rates in rad/s, ranges in m, magnetic values in nT.
    """

    sigma_v_mps: NDArray[np.float64]
    sigma_yaw_rate_rps: NDArray[np.float64]
    bias_v_mps: NDArray[np.float64]
    bias_yaw_rate_rps: NDArray[np.float64]
    sigma_range_m: NDArray[np.float64]
    sigma_mag_nt: NDArray[np.float64]

    @classmethod
    def draw(cls, config: SensorsConfig, n_uavs: int, rng: np.random.Generator) -> SensorModel:
        """Noise levels from the config (:func:`noise_levels`) and turn-on biases
        b ~ N(0, (bias_fraction sigma)^2)."""
        levels = noise_levels(config, n_uavs)
        bias = rng.standard_normal((2, n_uavs))
        return cls(
            sigma_v_mps=levels.sigma_v_mps,
            sigma_yaw_rate_rps=levels.sigma_yaw_rate_rps,
            bias_v_mps=bias[0] * levels.bias_v_sigma_mps,
            bias_yaw_rate_rps=bias[1] * levels.bias_yaw_rate_sigma_rps,
            sigma_range_m=levels.sigma_range_m,
            sigma_mag_nt=levels.sigma_mag_nt,
        )

    def odometry_errors(self, n_steps: int, rng: np.random.Generator
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Speed and yaw-rate errors (bias + white noise) for ``n_steps`` steps, ``(K, N)``."""
        white = rng.standard_normal((2, n_steps, self.sigma_v_mps.size))
        return (self.bias_v_mps + white[0] * self.sigma_v_mps,
                self.bias_yaw_rate_rps + white[1] * self.sigma_yaw_rate_rps)

    def range_noise(self, n_steps: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Standard-normal draws ``(K, N)``: entry ``[k, i]`` serves the pair led by UAV i."""
        return rng.standard_normal((n_steps, self.sigma_range_m.size))

    def mag_noise(self, n_steps: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Magnetometer white noise in nT, ``(K, N)``."""
        return rng.standard_normal((n_steps, self.sigma_mag_nt.size)) * self.sigma_mag_nt


def measure_ranges(positions_m: NDArray[np.float64], pairs: NDArray[np.int64],
                   unit_noise: NDArray[np.float64], sigma_range_m: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """Ranges of the step's pairs ``(P, 2)``: true distance plus noise.

    One range per pair and step; its noise is that of the worse radio of the two, drawn from
    ``unit_noise[pair[0]]``.
    """
    if pairs.size == 0:
        return np.empty(0)
    i, j = pairs[:, 0], pairs[:, 1]
    distance = np.hypot(*(positions_m[i, :2] - positions_m[j, :2]).T)
    sigma = np.maximum(sigma_range_m[i], sigma_range_m[j])
    return np.asarray(distance + unit_noise[i] * sigma)


def measure_magnetic(truth_map: MagneticMap, positions_m: NDArray[np.float64],
                     noise_nt: NDArray[np.float64]) -> NDArray[np.float64]:
    """Magnetometer readings: the truth map (bilinear) at the true positions plus noise."""
    return truth_map.interpolate(positions_m[:, 0], positions_m[:, 1]) + noise_nt


@dataclass(frozen=True)
class SensorFaults:
    """The sensor faults of one trial (``faults`` config section), drawn up front.

    Range arrays are ``(R, N)`` over radio steps, entry ``[r, i]`` serving the pair led by UAV
    i (as :meth:`SensorModel.range_noise`); magnetometer arrays ``(K, N)`` over magnetometer
    steps. ``*_uavs`` are ``(N,)`` masks of the UAVs a fault hits. Ranges in m, magnetic
    values in nT, times in s.
    """

    range_outlier_m: NDArray[np.float64]
    range_outlier_uavs: NDArray[np.bool_]
    range_bias_m: float
    range_bias_uavs: NDArray[np.bool_]
    mag_outlier_nt: NDArray[np.float64]
    mag_outlier_uavs: NDArray[np.bool_]
    mag_dropout: NDArray[np.bool_]
    mag_dropout_uavs: NDArray[np.bool_]
    mag_bias_nt: NDArray[np.float64]
    mag_drift_ntps: float
    mag_bias_uavs: NDArray[np.bool_]
    #: Whether any range (magnetometer) fault is on: a fault-free trial skips the arithmetic.
    affects_ranges: bool = field(init=False)
    affects_magnetic: bool = field(init=False)

    def __post_init__(self) -> None:
        # Frozen: the derived flags are set through object.__setattr__.
        object.__setattr__(self, "affects_ranges",
                           bool(self.range_outlier_m.any() or self.range_bias_m != 0))
        object.__setattr__(self, "affects_magnetic", bool(
            self.mag_outlier_nt.any() or self.mag_dropout.any() or self.mag_bias_nt.any()
            or self.mag_drift_ntps != 0))

    @classmethod
    def draw(cls, config: FaultsConfig, n_uavs: int, n_radio: int, n_mag: int,
             range_rng: np.random.Generator, mag_rng: np.random.Generator) -> SensorFaults:
        """Outlier sizes (``sigma`` times Student-t) where a uniform draw falls below the rate,
        dropouts likewise, and each magnetometer's random bias; a fault of rate 0 draws
        nothing."""
        ranges, outliers, dropouts = config.range_outliers, config.mag_outliers, \
            config.mag_dropouts
        bias = config.mag_bias
        return cls(
            range_outlier_m=_outliers(range_rng, ranges.rate, ranges.sigma_m, ranges.dof,
                                      (n_radio, n_uavs)),
            range_outlier_uavs=_uav_mask(ranges.uavs, n_uavs),
            range_bias_m=config.range_bias.bias_m,
            range_bias_uavs=_uav_mask(config.range_bias.uavs, n_uavs),
            mag_outlier_nt=_outliers(mag_rng, outliers.rate, outliers.sigma_nt, outliers.dof,
                                     (n_mag, n_uavs)),
            mag_outlier_uavs=_uav_mask(outliers.uavs, n_uavs),
            # A second generator: the dropouts do not move the outliers' numbers.
            mag_dropout=(mag_rng.spawn(1)[0].random((n_mag, n_uavs)) < dropouts.rate
                         if dropouts.rate > 0 else np.zeros((n_mag, n_uavs), dtype=bool)),
            mag_dropout_uavs=_uav_mask(dropouts.uavs, n_uavs),
            # Spawned after the dropouts' generator: their numbers do not move either.
            mag_bias_nt=bias.bias_nt + (mag_rng.spawn(1)[0].uniform(0.0, bias.random_nt, n_uavs)
                                        if bias.random_nt > 0 else np.zeros(n_uavs)),
            mag_drift_ntps=bias.drift_ntps,
            mag_bias_uavs=_uav_mask(bias.uavs, n_uavs),
        )

    def mag_offset_nt(self, time_s: float) -> NDArray[np.float64]:
        """``(N,)`` every magnetometer's bias and drift at ``time_s`` from GNSS loss, nT."""
        return np.where(self.mag_bias_uavs, self.mag_bias_nt + self.mag_drift_ntps * time_s, 0.0)

    def apply_to_ranges(self, step: int, pairs: NDArray[np.int64],
                        ranges_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Radio step ``step``'s ranges with the faults of either partner's radio; a range
        stays >= 0."""
        if pairs.size == 0 or not self.affects_ranges:
            return ranges_m
        i, j = pairs[:, 0], pairs[:, 1]
        hit = self.range_outlier_uavs[i] | self.range_outlier_uavs[j]
        biased = self.range_bias_uavs[i] | self.range_bias_uavs[j]
        faulty = ranges_m + np.where(hit, self.range_outlier_m[step, i], 0.0) \
            + np.where(biased, self.range_bias_m, 0.0)
        return np.asarray(np.maximum(faulty, 0.0))

    def apply_to_magnetic(self, step: int, time_s: float,
                          readings_nt: NDArray[np.float64]) -> NDArray[np.float64]:
        """Magnetometer step ``step``'s readings (at ``time_s`` from GNSS loss) with outliers,
        bias and drift added and dropouts set to NaN."""
        if not self.affects_magnetic:
            return readings_nt
        faulty = readings_nt + np.where(self.mag_outlier_uavs, self.mag_outlier_nt[step], 0.0) \
            + self.mag_offset_nt(time_s)
        faulty[self.mag_dropout[step] & self.mag_dropout_uavs] = np.nan
        return np.asarray(faulty)


def _outliers(rng: np.random.Generator, rate: float, sigma: float, dof: float,
              shape: tuple[int, int]) -> NDArray[np.float64]:
    """Errors ``sigma * t(dof)`` with probability ``rate``, 0 elsewhere."""
    if rate == 0 or sigma == 0:
        return np.zeros(shape)
    hit = rng.random(shape) < rate
    return np.where(hit, sigma * rng.standard_t(dof, shape), 0.0)


def _uav_mask(uavs: list[int], n_uavs: int) -> NDArray[np.bool_]:
    """``(N,)`` mask of ``uavs``; an empty list means every UAV."""
    mask = np.zeros(n_uavs, dtype=bool)
    mask[uavs if uavs else slice(None)] = True
    return mask
