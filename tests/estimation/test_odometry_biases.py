"""The odometry's turn-on biases as particle states: the filter learns them from the map and
then follows the UAV with less process noise than a filter that leaves them out."""

import math

import numpy as np
import pytest
from lane_flight import fly_lanes

from coopnav.config import FilterConfig, resolve_config
from coopnav.estimation.cooperative import odometry_biases
from coopnav.estimation.particle import (
    MagneticParticleFilter,
    OdometryBiases,
    ParticleFilterSettings,
)
from coopnav.maps import synthetic_map
from coopnav.sensors import SensorModel

FLIGHT_S = 300.0
#: Turn-on biases far beyond the paper's (a tenth of the white noise's sigma), so that they
#: tell within minutes: 1 m/s and 0.02 deg/s (72 deg/h).
BIAS_V_MPS = 1.0
BIAS_W_RPS = math.radians(0.02)
PRIOR = OdometryBiases(1.5 * BIAS_V_MPS, 1.5 * BIAS_W_RPS, walk=0.1)


@pytest.fixture(scope="module")
def field_map(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
        return synthetic_map(seed=3, width_km=30, height_km=10, spacing_m=200)


def fly(field_map, biases: OdometryBiases | None, scale: float, seed: int):
    """Four UAVs east along lanes 1 km apart; the filter has UAV 0's biased odometry and
    every UAV's reading each 0.2 s. Returns the errors and the filter's bias estimate."""
    truth = np.array([2000.0, 3500.0])
    settings = ParticleFilterSettings.from_config(
        FilterConfig(particles=1000, process_noise_scale=scale, wide_noise_share=0.0))
    pf = MagneticParticleFilter(field_map, settings, [*truth, 0.0], 1.0, math.radians(0.1),
                                np.random.default_rng(seed + 100), with_gamma=True,
                                odometry_biases=biases)
    errors = list(fly_lanes(field_map, pf, truth, np.random.default_rng(seed), FLIGHT_S,
                            BIAS_V_MPS, BIAS_W_RPS))
    return np.array(errors), pf.odometry_bias_estimate()


def test_the_filter_learns_the_biases_and_follows_with_less_noise(field_map):
    errors, estimate = fly(field_map, PRIOR, 2.0, 0)
    plain, none = fly(field_map, None, 2.0, 0)
    assert none.size == 0
    # Drawn from a prior 1.5 times as wide, the estimates end near the true biases.
    assert abs(estimate[0] - BIAS_V_MPS) < 0.3 * BIAS_V_MPS
    assert abs(estimate[1] - BIAS_W_RPS) < 0.3 * BIAS_W_RPS
    # Without the states the same filter cannot follow the biased heading.
    assert errors[-300:].mean() < 0.5 * plain[-300:].mean()


def test_the_prior_is_the_sensors_bias_fraction_of_their_noise():
    config = resolve_config(overrides=["scenario.n_uavs=3", "filter.odometry_biases=estimated",
                                       "sensors.per_uav={2={bias_fraction=0.5}}"])
    sensors = SensorModel.draw(config.sensors, 3, np.random.default_rng(0))
    for uav, fraction in ((0, 0.1), (2, 0.5)):
        biases = odometry_biases(config, uav)
        assert biases is not None
        assert biases.sigma_v_mps == pytest.approx(fraction * sensors.sigma_v_mps[uav])
        assert biases.sigma_yaw_rate_rps == pytest.approx(
            fraction * sensors.sigma_yaw_rate_rps[uav])
        assert biases.walk == config.filter.odometry_bias_walk
    assert odometry_biases(resolve_config(preset="paper"), 0) is None


def test_the_walk_is_its_fraction_of_the_prior_per_hour():
    biases = OdometryBiases(0.03, 1e-5, walk=0.2)
    walk_v, walk_w = biases.walk_sigmas(900.0)
    assert (walk_v, walk_w) == pytest.approx((0.2 * 0.03 * 0.5, 0.2 * 1e-5 * 0.5))
