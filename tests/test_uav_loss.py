"""UAV loss in flight (``faults.uav_loss``): the lost UAV stops, falls silent, and the others
find out from its silence alone, drop it from their filters and fly on."""

from __future__ import annotations

import numpy as np
import pytest

from cli_helpers import assert_user_error, run
from coopnav.config import Config, resolve_config
from coopnav.errors import CoopnavError
from coopnav.metrics import distance_error_series, position_errors_m, summarize
from coopnav.simulation import TrialRecord, run_trial

SEED = 5
LOST, LOST_AT_S = 2, 15.0
TIMEOUT_S = 4.0


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


# One numba thread and the 45 km map: the shared fixtures of tests/conftest.py.
pytestmark = pytest.mark.usefixtures("one_numba_thread")


def config(*overrides: str, n: int = 4) -> Config:
    return resolve_config(overrides=[
        "estimator=cooperative", f"scenario.n_uavs={n}", "scenario.duration_s=60",
        "filter.particles=200", f"comms.silence_timeout_s={TIMEOUT_S}",
        f"faults.uav_loss=[{{uav={LOST}, time_s={LOST_AT_S}}}]", *overrides])


@pytest.fixture(scope="module")
def tracked(nav_map) -> TrialRecord:
    return run_trial(config(), SEED, nav_map)


def test_the_lost_uav_stops_and_falls_silent(tracked):
    assert tracked.lost_at_s.tolist() == [np.inf, np.inf, LOST_AT_S, np.inf]
    k_lost = round(LOST_AT_S / tracked.dt_s)
    assert (tracked.truth[k_lost:, LOST] == tracked.truth[k_lost, LOST]).all()
    assert (np.diff(tracked.truth[:k_lost, LOST, 0]) > 0).all()
    after = tracked.radio_step_k * tracked.dt_s >= LOST_AT_S
    assert np.isnan(tracked.magnetic_nt[after, LOST]).all()
    assert (tracked.partner[after] != LOST).all() and (tracked.partner[after, LOST] == -1).all()
    assert (tracked.lag_steps[after, LOST] == -1).all()
    assert (tracked.partner[~after] == LOST).any()


def test_the_others_drop_it_after_the_silence_timeout_and_fly_on(tracked):
    radio_dt = tracked.dt_s * (tracked.radio_step_k[1] - tracked.radio_step_k[0])
    t = tracked.config.scenario.tracked_uav
    dropped = np.isnan(tracked.crl_xy_m[:, LOST, 0])
    assert dropped.any() and np.isfinite(np.delete(tracked.crl_xy_m, LOST, axis=1)).all()
    first = int(np.argmax(dropped))
    assert dropped[first:].all()  # for good
    detected_s = tracked.radio_step_k[first] * tracked.dt_s
    assert LOST_AT_S + TIMEOUT_S <= detected_s <= LOST_AT_S + TIMEOUT_S + 2.0
    # The filter stalls while it waits for the lost UAV's entries, then catches up.
    filter_time_s = (tracked.filter_radio_step[:, t] + 1) * radio_dt
    stalled = (tracked.radio_step_k * tracked.dt_s > LOST_AT_S) & ~dropped
    assert (filter_time_s[stalled] <= LOST_AT_S + radio_dt).all()
    assert filter_time_s[-1] >= tracked.config.scenario.duration_s - 2.0
    assert np.isfinite(tracked.estimate).all() and tracked.events == []


def test_metrics_leave_the_lost_uav_out_from_its_loss(tracked):
    summary = summarize(tracked)
    assert summary["uavs_lost"] == 1
    errors = position_errors_m(tracked.estimate, tracked.truth)
    flying = np.ones(errors.shape, dtype=bool)
    flying[tracked.time_s >= LOST_AT_S, LOST] = False
    assert summary["mean_position_error_all_m"] == pytest.approx(errors[flying].mean())
    assert summary["mean_position_error_m"] == pytest.approx(errors[:, 0].mean())
    time_s, error, _ = distance_error_series(tracked)
    with_lost = np.flatnonzero((np.array(np.triu_indices(4, 1)) == LOST).any(axis=0))
    assert np.isnan(error[time_s >= LOST_AT_S][:, with_lost]).all()
    assert np.isfinite(np.delete(error, with_lost, axis=1)).all()
    assert 0 < summary["distance_error_measured_m"] < 5


def test_per_vehicle_filters_of_the_lost_uav_stop(nav_map):
    record = run_trial(config('filter.mode="per-vehicle"', n=3), SEED, nav_map)
    after = record.radio_step_k * record.dt_s >= LOST_AT_S + TIMEOUT_S + 2.0
    assert (record.filter_radio_step[after, LOST] == -1).all()
    survivors = np.delete(record.filter_radio_step[after], LOST, axis=1)
    assert (np.diff(survivors, axis=0) >= 0).all() and survivors[-1].min() > survivors[0].max()
    assert np.isfinite(record.estimate).all()
    assert summarize(record)["uavs_lost"] == 1
    # Its filter reports no ESS once it is lost; before, it had one.
    lost = record.radio_step_k * record.dt_s >= LOST_AT_S
    assert np.isnan(record.ess[lost, LOST]).all()
    assert np.isfinite(record.ess[~lost, LOST][-5:]).all()
    assert np.isfinite(np.delete(record.ess, LOST, axis=1)[lost]).all()


@pytest.mark.parametrize(("overrides", "fragment"), [
    (["faults.uav_loss=[{uav=0, time_s=5}]"], "names the tracked UAV 0"),
    (["faults.uav_loss=[{uav=1, time_s=5}, {uav=1, time_s=9}]"], "names a UAV twice"),
    (["faults.uav_loss=[{uav=8, time_s=5}]"], "faults.uav_loss names UAV 8"),
    (["faults.uav_loss=[{uav=1, time_s=-5}]"], "faults.uav_loss"),
    (["comms.silence_timeout_s=0"], "comms.silence_timeout_s"),
])
def test_bad_losses_name_their_key(overrides, fragment):
    with pytest.raises(CoopnavError, match=fragment):
        resolve_config(overrides=["scenario.n_uavs=4", *overrides])


def test_a_bad_loss_on_the_command_line_is_one_line(tmp_path):
    result = run("run", "--set", "faults.uav_loss=[{uav=0, time_s=60}]", "--out",
                 tmp_path / "out")
    assert_user_error(result, "faults.uav_loss", "tracked UAV")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
