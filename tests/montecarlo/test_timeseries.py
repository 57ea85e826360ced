"""Per-trial time series of a batch: opt-in, written by the workers, outside the batch's
identity."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import xarray as xr

from cli_helpers import run
from coopnav.errors import CoopnavError
from coopnav.montecarlo import Backend, run_batch, trial_seeds
from coopnav.montecarlo._trial import TrialTask, batch_config, config_sha256, run_trial_row

SHORT = ["--set", "estimator=dead-reckoning", "--set", "scenario.n_uavs=2", "--set",
         "scenario.duration_s=30", "--workers", "1"]


def _tracked_mean_error_m(path, tracked):
    with xr.open_dataset(path) as ds:
        error = np.hypot(ds["estimate_x_m"] - ds["truth_x_m"], ds["estimate_y_m"] - ds["truth_y_m"])
        return float(error.isel(uav=tracked).mean())


def test_pool_workers_write_time_series_that_reproduce_the_table(dead_reckoning, two_workers,
                                                                tmp_path):
    result = run_batch(dead_reckoning, 2, tmp_path, seed=9, backend=two_workers,
                       timeseries=True)
    assert result.ran == 2 and result.failed == 0
    paths = sorted((tmp_path / "timeseries").iterdir())
    assert [path.name for path in paths] == ["trial-000000.nc", "trial-000001.nc"]
    rows = pq.read_table(tmp_path / "trials.parquet").to_pylist()
    tracked = dead_reckoning.scenario.tracked_uav
    for path, row in zip(paths, rows, strict=True):
        assert _tracked_mean_error_m(path, tracked) == pytest.approx(
            row["mean_position_error_m"], rel=1e-6)
    assert rows[0]["mean_position_error_m"] != rows[1]["mean_position_error_m"]


def test_without_the_flag_there_is_no_timeseries_folder(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 2, tmp_path, backend=Backend(workers=1))
    assert not (tmp_path / "timeseries").exists()


def test_the_flag_leaves_the_batch_resumable_and_covers_only_trials_flown(tmp_path):
    out = tmp_path / "batch"
    assert run("mc", "--trials", 2, "--out", out, *SHORT).exit_code == 0
    identity = (out / "batch.json").read_text()
    result = run("mc", "--trials", 3, "--out", out, "--timeseries", *SHORT)
    assert result.exit_code == 0, result.output
    assert "1 trials run, 2 on disk already" in result.stdout
    assert [path.name for path in (out / "timeseries").iterdir()] == ["trial-000002.nc"]
    assert (out / "batch.json").read_text() == identity
    table = pq.read_table(out / "trials.parquet")
    assert len(set(table.column("config_sha256").to_pylist())) == 1
    again = run("mc", "--trials", 3, "--out", out, *SHORT)
    assert "0 trials run, 3 on disk already" in again.stdout
    assert json.loads((out / "summary.json").read_text())["trials_done"] == 3


def test_a_worker_that_does_not_see_the_folder_stops_the_batch(dead_reckoning, tmp_path):
    config = batch_config(dead_reckoning)
    task = TrialTask(config, config_sha256(config), 0, trial_seeds(0, 1)[0],
                     tmp_path / "elsewhere" / "trial-000000.nc")
    with pytest.raises(CoopnavError, match="shared filesystem"):
        run_trial_row(task)
