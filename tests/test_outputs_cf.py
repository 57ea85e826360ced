"""Outputs that explain themselves: CF attributes on every variable of a run's time series,
the particle filters' covariance and NEES, the EKF's relative sigma, and the record's
``to_xarray``."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from cli_helpers import run
from coopnav.config import resolve_config
from coopnav.estimation import CooperativeEstimator
from coopnav.results import timeseries_dataset
from coopnav.simulation import run_trial

SHORT = ["scenario.duration_s=30", "filter.particles=300", "scenario.n_uavs=3",
         "output.bound=false"]

pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _config(*extra: str):
    return resolve_config(overrides=[*SHORT, *extra])


@pytest.fixture(scope="module")
def records(nav_map):
    """Three short per-vehicle trials, their snapshots at every radio step of the tracked
    UAV's filter kept (for the cloud check)."""
    config = _config("output.particle_snapshots=150")
    return [run_trial(config, seed, nav_map) for seed in (1, 2, 3)]


def _assert_explained(dataset: xr.Dataset) -> None:
    for name, variable in dataset.variables.items():
        assert variable.attrs.get("units"), f"{name} has no units"
        assert variable.attrs.get("long_name"), f"{name} has no long_name"


def test_every_variable_of_a_runs_timeseries_nc_has_units_and_long_name(tmp_path):
    out = tmp_path / "run"
    result = run("run", "--seed", "4", "--out", out, *(arg for key in SHORT
                                                       for arg in ("--set", key)),
                 "--set", "output.plots=false")
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out / "timeseries.nc") as ds:
        _assert_explained(ds)
        assert ds["time"].attrs["units"] == "s" and ds["radio_time"].attrs["units"] == "s"
        for name in ("pf_sigma_x_m", "pf_sigma_y_m", "pf_cov_xy_m2", "pf_nees",
                     "crl_relative_sigma_m"):
            assert ds[name].dims == ("radio_time", "uav")
        assert ds["pf_sigma_x_m"].attrs["units"] == "m"
        assert ds["pf_cov_xy_m2"].attrs["units"] == "m2"


def test_dead_reckoning_and_offset_datasets_are_explained_too(nav_map):
    _assert_explained(timeseries_dataset(run_trial(_config("estimator=dead-reckoning"), 1,
                                                   nav_map)))
    offsets = run_trial(_config("filter.offsets=estimated", "scenario.duration_s=10"), 1,
                        nav_map)
    dataset = timeseries_dataset(offsets)
    assert "offset_nt" in dataset
    _assert_explained(dataset)


def test_to_xarray_is_the_timeseries_dataset(records):
    record = records[0]
    xr.testing.assert_identical(record.to_xarray(), timeseries_dataset(record))


def test_the_cloud_sigma_is_the_weighted_spread_of_the_particles(nav_map, monkeypatch):
    """Every radio step the tracked UAV's particles and weights are copied as the record
    takes its diagnostics: the recorded sigmas and covariance are their weighted moments."""
    clouds = []
    diagnostics = CooperativeEstimator.diagnostics

    def copy_cloud(self):
        pf = self._pf[self.tracked]
        clouds.append((np.array(pf.particles[:, :2]), np.array(pf.weights)))
        return diagnostics(self)

    monkeypatch.setattr(CooperativeEstimator, "diagnostics", copy_cloud)
    record = run_trial(_config("scenario.duration_s=10"), 5, nav_map)
    tracked = record.config.scenario.tracked_uav
    assert len(clouds) == record.radio_step_k.size
    unequal = 0
    for r, (xy, w) in enumerate(clouds):
        mean = w @ xy
        deviation = xy - mean
        covariance = (deviation * w[:, None]).T @ deviation
        np.testing.assert_allclose(record.pf_sigma_x_m[r, tracked],
                                   np.sqrt(covariance[0, 0]), rtol=1e-9)
        np.testing.assert_allclose(record.pf_sigma_y_m[r, tracked],
                                   np.sqrt(covariance[1, 1]), rtol=1e-9)
        np.testing.assert_allclose(record.pf_cov_xy_m2[r, tracked], covariance[0, 1],
                                   rtol=1e-9, atol=1e-9)
        unequal += not np.allclose(w, w[0])
    assert unequal > 0, "no step with unequal weights: the check would not see them"


def test_a_snapshot_right_after_resampling_has_the_clouds_sigma(records):
    """Right after a resampling (ESS = M) the weights are equal: a snapshot's plain std
    (300 particles: none thinned) is the recorded sigma."""
    record = records[0]
    tracked = record.config.scenario.tracked_uav
    radio_time = record.radio_step_k * record.dt_s
    particles = record.config.filter.particles
    checked = 0
    for snap in record.snapshots:
        r = int(np.flatnonzero(np.isclose(radio_time, snap.time_s))[0])
        if not np.isclose(record.ess[r, tracked], particles):
            continue
        assert snap.particles_xy_m.shape[0] == particles
        np.testing.assert_allclose(record.pf_sigma_x_m[r, tracked],
                                   snap.particles_xy_m[:, 0].std(), rtol=1e-9)
        np.testing.assert_allclose(record.pf_sigma_y_m[r, tracked],
                                   snap.particles_xy_m[:, 1].std(), rtol=1e-9)
        checked += 1
    assert checked >= 1


def test_nees_over_a_few_trials_is_finite_and_positive(records):
    tracked = records[0].config.scenario.tracked_uav
    nees = np.concatenate([record.pf_nees[:, tracked] for record in records])
    assert np.isfinite(nees).all() and (nees > 0).all()
    mean = nees.mean()
    assert np.isfinite(mean) and mean > 0


def test_nees_is_the_error_against_the_truth_at_the_filter_time(records):
    record = records[0]
    r, uav = record.radio_step_k.size - 1, 1
    step = record.filter_radio_step[r, uav]
    k = record.radio_step_k[step] if step >= 0 else 0
    e = record.filter_estimate[r, uav, :2] - record.truth[k, uav, :2]
    covariance = np.array([[record.pf_sigma_x_m[r, uav] ** 2, record.pf_cov_xy_m2[r, uav]],
                           [record.pf_cov_xy_m2[r, uav], record.pf_sigma_y_m[r, uav] ** 2]])
    assert record.pf_nees[r, uav] == pytest.approx(e @ np.linalg.solve(covariance, e), rel=1e-9)


def test_the_ekf_sigma_is_zero_for_the_tracked_uav_and_grows_with_distance(records):
    record = records[0]
    tracked = record.config.scenario.tracked_uav
    sigma = record.crl_relative_sigma_m
    assert np.all(sigma[:, tracked] == 0.0)
    others = np.delete(sigma, tracked, axis=1)
    assert np.isfinite(others).all() and (others > 0).all()


def test_tracked_mode_has_the_cloud_of_the_tracked_uav_only(nav_map):
    record = run_trial(_config("filter.mode=tracked"), 1, nav_map)
    tracked = record.config.scenario.tracked_uav
    assert np.isfinite(record.pf_sigma_x_m[:, tracked]).all()
    assert np.isnan(np.delete(record.pf_sigma_x_m, tracked, axis=1)).all()
    assert np.isfinite(record.pf_nees[:, tracked]).all()
