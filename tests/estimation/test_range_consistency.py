"""The tracked UAV's EKF's normalized innovation squared over a cooperative flight: about 1
per range with the default (consistent) noise model, well above 1 with the authors' tuning,
which trusts the ranges more than their noise warrants (docs/method.md section 3)."""

import numpy as np
import pytest

from coopnav.config import resolve_config
from coopnav.metrics import summarize
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map

#: Four UAVs for 200 s, few particles and no bound: the EKF is what is checked.
SETTINGS = ["scenario.n_uavs=4", "scenario.duration_s=200", "filter.particles=100",
            "output.bound=false", "output.plots=false"]


def _flight(preset, seed):
    config = resolve_config(None, preset, SETTINGS)
    return run_trial(config, seed, load_navigation_map(config.map))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_consistent_ekf_has_unit_nis_and_the_authors_tuning_does_not(seed):
    consistent, authors = _flight("demo", seed), _flight("paper", seed)
    for record in (consistent, authors):
        # Two ranges a radio step (four UAVs, one matching), every one of them used.
        used = np.diff(record.crl_nis_ranges, prepend=0)
        assert set(used[1:]) <= {0, 2} and record.crl_nis_ranges[-1] > 1500
        summary = summarize(record)
        assert summary["crl_nis_mean"] == pytest.approx(
            record.crl_nis_sum[-1] / record.crl_nis_ranges[-1])
        per_step = record.to_xarray()["crl_nis"]
        assert per_step.attrs["units"] == "1" and "innovation" in per_step.attrs["long_name"]
        np.testing.assert_allclose(per_step.values, record.crl_nis, rtol=1e-6)
    assert 0.8 < summarize(consistent)["crl_nis_mean"] < 1.3
    assert summarize(authors)["crl_nis_mean"] > 1.8


def test_dead_reckoning_records_no_innovations():
    config = resolve_config(None, "demo", [*SETTINGS, "estimator=dead-reckoning"])
    record = run_trial(config, 0, load_navigation_map(config.map))
    assert not record.crl_nis_ranges.any() and np.isnan(record.crl_nis).all()
    assert summarize(record)["crl_nis_mean"] is None
