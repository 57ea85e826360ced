"""Faults in flight (config section ``faults``): each is applied where the readings are made,
as configured, and a cooperative run through it completes with finite estimates."""

from __future__ import annotations

import numpy as np
import pytest

from cli_helpers import assert_user_error, run
from coopnav.config import Config, resolve_config
from coopnav.errors import CoopnavError
from coopnav.metrics import summarize
from coopnav.seeding import stream
from coopnav.simulation import TrialRecord, run_trial
from coopnav.world import build_world

Z = 5.0  # tolerance of statistical checks, in standard errors
SEED = 11
N_UAVS = 4


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def dead_reckoning(*overrides: str, duration_s: float = 60.0) -> Config:
    """Dead reckoning flies open loop: the truth, and so the fault-free readings, are the
    same with and without a fault, and the readings differ by the fault alone."""
    return resolve_config(overrides=["estimator=dead-reckoning", f"scenario.n_uavs={N_UAVS}",
                                     f"scenario.duration_s={duration_s}", *overrides])


def cooperative(*overrides: str, n: int = 3, duration_s: float = 30.0) -> Config:
    return resolve_config(overrides=[
        "estimator=cooperative", f"scenario.n_uavs={n}", f"scenario.duration_s={duration_s}",
        "filter.particles=200", *overrides])


@pytest.fixture(scope="module")
def clean(nav_map) -> TrialRecord:
    return run_trial(dead_reckoning(), SEED, nav_map)


def fly(nav_map, config: Config) -> TrialRecord:
    return run_trial(config, SEED, nav_map)


def test_faults_are_off_by_default() -> None:
    config = Config()
    assert config.faults.range_outliers.rate == 0 and config.faults.mag_dropouts.rate == 0
    assert config.faults.link_outages == [] and config.faults.truth_altitude_offset_m == 0
    assert config.filter.range_gate_probability is None
    assert config.filter.likelihood == "gaussian"


def test_no_fault_leaves_the_trial_unchanged(nav_map, clean) -> None:
    again = fly(nav_map, dead_reckoning("faults.range_bias.uavs=[1]", "faults.mag_bias.uavs=[2]"))
    np.testing.assert_array_equal(again.range_m, clean.range_m)
    np.testing.assert_array_equal(again.magnetic_nt, clean.magnetic_nt)
    np.testing.assert_array_equal(again.truth, clean.truth)


def test_faults_are_set_with_toml_values() -> None:
    config = resolve_config(overrides=[
        "faults.range_outliers={rate=0.01, sigma_m=50}",
        "faults.link_outages=[{uavs=[1, 2], start_s=100, end_s=200}]",
        "faults.initial_error.offset_m=[30, -20]"])
    assert config.faults.range_outliers.rate == 0.01
    assert config.faults.link_outages[0].uavs == [1, 2]
    assert config.faults.initial_error.offset_m == (30.0, -20.0)


@pytest.mark.parametrize(("overrides", "key"), [
    (["faults.mag_dropouts.uavs=[9]"], "faults.mag_dropouts.uavs"),
    (["faults.link_outages=[{uavs=[0, 8], start_s=1, end_s=2}]"], "faults.link_outages"),
    (["faults.link_outages=[{uavs=[0, 1], start_s=5, end_s=2}]"], "faults.link_outages"),
    (["faults.range_outliers.rate=1.5"], "faults.range_outliers.rate"),
    (["faults.truth_altitude_offset_m=-10"], "faults.truth_altitude_offset_m"),
])
def test_bad_faults_name_their_key(overrides: list[str], key: str) -> None:
    with pytest.raises(CoopnavError, match=key):
        resolve_config(overrides=overrides)


def test_a_bad_fault_on_the_command_line_is_one_line(tmp_path) -> None:
    result = run("run", "--set", "faults.link_outages=[{uavs=[0, 1], start_s=9, end_s=3}]",
                 "--out", tmp_path / "out")
    assert_user_error(result, "faults.link_outages", "end_s must be after start_s")
    assert not (tmp_path / "out" / "summary.json").exists()


def test_range_outliers_hit_at_the_rate(nav_map, clean) -> None:
    rate = 0.2
    faulty = fly(nav_map, dead_reckoning(f"faults.range_outliers={{rate={rate}, sigma_m=50}}"))
    ranged = np.isfinite(clean.range_m)
    np.testing.assert_array_equal(np.isfinite(faulty.range_m), ranged)
    # Both partners record the pair's one range: count each pair once.
    lead = ranged & (np.arange(N_UAVS) < clean.partner)
    hit = faulty.range_m[lead] != clean.range_m[lead]
    assert abs(hit.mean() - rate) < Z * np.sqrt(rate * (1 - rate) / hit.size)
    assert np.median(np.abs(faulty.range_m[lead] - clean.range_m[lead])[hit]) > 10.0


def test_a_biased_radio_is_off_by_its_bias(nav_map, clean) -> None:
    faulty = fly(nav_map, dead_reckoning("faults.range_bias={bias_m=7.5, uavs=[1]}"))
    ranged = np.isfinite(clean.range_m)
    with_1 = ranged & ((np.arange(N_UAVS) == 1) | (clean.partner == 1))
    assert with_1.any() and (ranged & ~with_1).any()
    np.testing.assert_allclose(faulty.range_m[with_1] - clean.range_m[with_1], 7.5, atol=1e-9)
    np.testing.assert_array_equal(faulty.range_m[ranged & ~with_1],
                                  clean.range_m[ranged & ~with_1])


def test_magnetometer_outliers_hit_at_the_rate(nav_map, clean) -> None:
    rate = 0.1
    faulty = fly(nav_map, dead_reckoning(f"faults.mag_outliers={{rate={rate}, sigma_nt=300}}"))
    hit = faulty.magnetic_nt != clean.magnetic_nt
    assert abs(hit.mean() - rate) < Z * np.sqrt(rate * (1 - rate) / hit.size)
    assert np.isfinite(faulty.magnetic_nt).all()


def test_dropouts_are_nan_at_the_rate_on_the_named_uav(nav_map, clean) -> None:
    rate = 0.3
    faulty = fly(nav_map, dead_reckoning(f"faults.mag_dropouts={{rate={rate}, uavs=[2]}}"))
    missing = np.isnan(faulty.magnetic_nt)
    assert not missing[:, [0, 1, 3]].any()
    column = missing[:, 2]
    assert abs(column.mean() - rate) < Z * np.sqrt(rate * (1 - rate) / column.size)
    kept = ~missing
    np.testing.assert_array_equal(faulty.magnetic_nt[kept], clean.magnetic_nt[kept])


def test_magnetometer_bias_and_drift(nav_map, clean) -> None:
    faulty = fly(nav_map, dead_reckoning("faults.mag_bias={bias_nt=20, drift_ntps=0.5}"))
    time_s = clean.radio_step_k * clean.dt_s
    expected = np.broadcast_to((20 + 0.5 * time_s)[:, None], clean.magnetic_nt.shape)
    np.testing.assert_allclose(faulty.magnetic_nt - clean.magnetic_nt, expected, rtol=0,
                               atol=1e-9)


def test_a_link_outage_cuts_the_pair_in_its_window_only(nav_map) -> None:
    config = dead_reckoning("comms.schedule=full",
                            "faults.link_outages=[{uavs=[0, 1], start_s=10, end_s=30}]")
    record = fly(nav_map, config)
    time_s = record.radio_step_k * record.dt_s
    inside = (time_s >= 10) & (time_s < 30)
    paired = (record.partner[:, 0] == 1)
    assert paired[~inside].any()
    assert not paired[inside].any()
    assert (record.partner[inside] >= 0).any(), "the others still range"


def test_initial_error_offsets_the_estimators_not_the_truth(nav_map, clean) -> None:
    record = fly(nav_map, dead_reckoning("faults.initial_error={offset_m=[30, -20], "
                                         "heading_deg=2}"))
    np.testing.assert_array_equal(record.truth[0], clean.truth[0])
    for poses in (record.estimate, record.dead_reckoning):
        np.testing.assert_allclose(poses[0, :, :2] - clean.estimate[0, :, :2],
                                   np.broadcast_to([30.0, -20.0], (N_UAVS, 2)), atol=1e-9)
        np.testing.assert_allclose(poses[0, :, 2] - clean.estimate[0, :, 2], np.deg2rad(2.0),
                                   atol=1e-12)


def test_truth_flown_above_the_map(nav_map) -> None:
    config = dead_reckoning("faults.truth_altitude_offset_m=200")
    world = build_world(config, nav_map, stream(SEED, "map_error"))
    assert world.navigation is nav_map
    expected = nav_map.upward(by_m=200.0)
    assert world.truth.altitude_m == nav_map.altitude_m + 200.0
    np.testing.assert_allclose(world.truth.anomaly_nt, expected.anomaly_nt)
    assert np.std(world.truth.anomaly_nt) < np.std(nav_map.anomaly_nt)


FAULTS = {
    "range-outliers": ["faults.range_outliers={rate=0.05, sigma_m=50}"],
    "range-bias": ["faults.range_bias={bias_m=5, uavs=[1]}"],
    "mag-outliers": ["faults.mag_outliers={rate=0.05, sigma_nt=500}"],
    "mag-dropouts": ["faults.mag_dropouts={rate=0.3}"],
    "mag-drift": ["faults.mag_bias={bias_nt=10, drift_ntps=0.5, uavs=[0]}"],
    "link-outage": ["faults.link_outages=[{uavs=[0, 1, 2], start_s=5, end_s=20}]"],
    "initial-error": ["faults.initial_error={offset_m=[20, 20], heading_deg=1}"],
    "uav-loss": ["faults.uav_loss=[{uav=1, time_s=5}]", "comms.silence_timeout_s=3"],
    "truth-altitude": ["faults.truth_altitude_offset_m=100"],
    "student-t": ["faults.mag_outliers={rate=0.05, sigma_nt=500}", "filter.likelihood=student-t"],
}


@pytest.mark.parametrize("overrides", FAULTS.values(), ids=FAULTS)
def test_cooperative_run_through_a_fault_stays_finite(nav_map, overrides: list[str]) -> None:
    record = fly(nav_map, cooperative(*overrides))
    assert np.isfinite(record.estimate).all()
    summary = summarize(record)
    assert np.isfinite(summary["mean_position_error_m"])
    assert summary["rejected_ranges"] == 0


def test_the_gate_rejects_injected_outliers(nav_map) -> None:
    gate = "filter.range_gate_probability=0.999999"
    clean = summarize(fly(nav_map, cooperative(gate, "filter.ekf_noise=consistent")))
    assert clean["rejected_ranges"] == 0
    faulty = fly(nav_map, cooperative(gate, "filter.ekf_noise=consistent",
                                      "faults.range_outliers={rate=0.2, sigma_m=100}"))
    summary = summarize(faulty)
    assert summary["rejected_ranges"] > 0
    assert np.all(np.diff(faulty.rejected_ranges) >= 0)
    assert summary["rejected_ranges"] == faulty.rejected_ranges[-1]
