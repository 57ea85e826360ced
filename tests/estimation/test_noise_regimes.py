"""Two process-noise regimes as a Markov state of every particle: the chain keeps its share
and dwell, a wide particle spreads by the wide noise, and a filter with the two follows an
error it was not told of where the one noise alone loses the UAV."""

import math

import numpy as np
import pytest
from lane_flight import DT_S, SIGMA_V_MPS, SPEED_MPS, fly_lanes

from coopnav.config import FilterConfig
from coopnav.estimation import kernels, reference
from coopnav.estimation.particle import MagneticParticleFilter, ParticleFilterSettings
from coopnav.maps import synthetic_map


def settings(share: float, dwell_s: float = 300.0, scale: float = 2.0) -> ParticleFilterSettings:
    return ParticleFilterSettings.from_config(FilterConfig(
        particles=2000, process_noise_scale=scale, wide_noise_share=share,
        wide_noise_dwell_s=dwell_s))


def propagate(module, m: int, wide, key: int, sigma_v: float, factor: float, enter: float,
              leave: float, n_samples: int = 2):
    """One call of ``module.propagate`` on ``m`` particles at the origin heading east."""
    x, y, heading, gamma = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    trig = np.vstack([np.ones(m), np.zeros(m), np.ones(m), np.zeros(m)])
    zero = np.zeros(m)
    module.propagate(x, y, heading, gamma, trig, np.full(n_samples, SPEED_MPS),
                     np.zeros(n_samples), DT_S, np.uint64(key), sigma_v, 1e-4, 0.0, False,
                     zero, zero, 0.0, 0.0, False, wide, factor, enter, leave, True)
    return x


def test_switch_probabilities_keep_the_share_in_the_steady_state():
    s = settings(0.25, dwell_s=60.0)
    enter, leave = s.switch_probabilities(0.2)
    assert leave == pytest.approx(1.0 - math.exp(-0.2 / 60.0), rel=1e-12)
    assert enter / (enter + leave) == pytest.approx(0.25, rel=1e-12)
    assert settings(0.0).switch_probabilities(0.2)[0] == 0.0
    assert not settings(0.0).regimes and s.regimes


@pytest.mark.parametrize("module", [kernels, reference])
def test_the_chain_keeps_its_share_and_leaves_at_its_rate(module):
    m, share, enter, leave = 20000, 0.2, 0.01, 0.04
    rng = np.random.default_rng(4)
    wide = (rng.random(m) < share).astype(float)
    left = stayed = 0
    shares = []
    for call in range(200):
        before = wide.copy()
        propagate(module, m, wide, 1000 + call, SIGMA_V_MPS, 5.0, enter, leave)
        was = before > 0.5
        left += int(np.sum(was & (wide < 0.5)))
        stayed += int(np.sum(was))
        shares.append(wide.mean())
    # The steady state enter / (enter + leave) = 0.2, and the per-call leave rate 0.04: both
    # within four binomial standard errors.
    assert np.mean(shares) == pytest.approx(share, abs=4 * math.sqrt(share * (1 - share) / m))
    assert left / stayed == pytest.approx(leave, abs=4 * math.sqrt(leave / stayed))


@pytest.mark.parametrize("module", [kernels, reference])
def test_a_wide_particle_moves_with_the_wide_noise(module):
    m, factor = 40000, 5.0
    wide = (np.arange(m) % 2).astype(float)
    x = propagate(module, m, wide, 7, SIGMA_V_MPS, factor, 0.0, 0.0, n_samples=1)
    narrow_std, wide_std = np.std(x[wide < 0.5]), np.std(x[wide > 0.5])
    assert narrow_std == pytest.approx(SIGMA_V_MPS * DT_S, rel=0.03)
    assert wide_std == pytest.approx(factor * SIGMA_V_MPS * DT_S, rel=0.03)


@pytest.fixture(scope="module")
def field_map(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
        return synthetic_map(seed=3, width_km=30, height_km=10, spacing_m=200)


def fly_with_an_error_not_told(field_map, share: float, seed: int, flight_s: float = 500.0):
    """Four UAVs east along lanes 1 km apart; the filter starts 50 m off and believes the
    heading 1 deg off (its sigma 0.1 deg). Returns the errors and the wide regime's weight."""
    truth = np.array([2000.0, 3500.0])
    pf = MagneticParticleFilter(field_map, settings(share), [*(truth + 50.0), math.radians(1)],
                                1.0, math.radians(0.1), np.random.default_rng(seed + 100),
                                with_gamma=True)
    errors, shares = [], []
    for error in fly_lanes(field_map, pf, truth, np.random.default_rng(seed), flight_s):
        errors.append(error)
        shares.append(pf.wide_noise_share())
    return np.array(errors), np.array(shares)


def test_two_regimes_follow_an_error_the_one_noise_loses(field_map):
    errors, shares = fly_with_an_error_not_told(field_map, 0.1, 0)
    one, none = fly_with_an_error_not_told(field_map, 0.0, 0)
    assert not none.any()
    # The one noise (twice the odometry's) cannot turn its particles by the 1 deg they lack
    # and drifts off sideways; the wide particles can, and the weights move to them.
    assert errors[-250:].mean() < 0.25 * one[-250:].mean()
    assert shares.max() > 0.5
