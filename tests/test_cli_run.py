"""`coopnav run` as a user runs it: the files it writes, repeating a run from its config.toml,
and one-line errors with exit status 2 that write nothing."""

from __future__ import annotations

import json
import os

import numba
import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from coopnav.cli import app
from coopnav.config import resolve_config, validate_config
from coopnav.maps import synthetic_map

runner = CliRunner()
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SUMMARY_KEYS = ("mean_position_error_m", "mean_position_error_all_m", "dr_mean_position_error_m",
                "distance_error_measured_m", "distance_error_unmeasured_m", "lag_steps",
                "wall_time_s", "seed", "config")
DEAD_RECKONING = ["--set", "estimator=dead-reckoning"]
SHORT = [*DEAD_RECKONING, "--set", "scenario.duration_s=120", "--set", "scenario.n_uavs=3",
         "--seed", "5"]


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def assert_user_error(result, *fragments: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


@pytest.fixture(autouse=True, scope="module")
def private_cache(tmp_path_factory):
    """Module-scoped so that it is in place before the module-scoped first run."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
        yield


@pytest.fixture(autouse=True, scope="module")
def one_numba_thread():
    """Waking numba's thread pool for the few points of each 5 Hz magnetometer step costs
    milliseconds on a busy 2-core machine; results do not depend on the thread count."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    assert str(tmp_path_factory.getbasetemp()) in os.environ["COOPNAV_CACHE_DIR"]
    out = tmp_path_factory.mktemp("run") / "out"
    result = run("run", "--out", out, *SHORT)
    return out, result


def test_run_writes_a_summary_with_the_architecture_keys(first_run):
    out, result = first_run
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["seed"] == 5
    config = validate_config(summary["config"])
    assert (config.scenario.n_uavs, config.scenario.duration_s) == (3, 120.0)
    assert config.map.path is None  # the synthetic default map
    assert summary["distance_error_unmeasured_m"] is None  # N = 3: every pair is ranged
    assert summary["distance_error_measured_m"] > 0
    assert 0 < summary["mean_position_error_m"] < 100.0
    assert summary["wall_time_s"] > 0
    assert str(out) in result.stdout and "mean_position_error_m" in result.stdout


def test_the_written_config_repeats_the_run(first_run, tmp_path):
    out, _ = first_run
    summary = json.loads((out / "summary.json").read_text())
    config = resolve_config(out / "config.toml")
    assert config == validate_config(summary["config"])
    again = run("run", "--out", tmp_path / "again", "--config", out / "config.toml",
                "--seed", "5")
    assert again.exit_code == 0, again.output
    repeated = json.loads((tmp_path / "again" / "summary.json").read_text())
    for summary_dict in (summary, repeated):
        summary_dict.pop("wall_time_s")
    assert repeated == summary
    other_seed = run("run", "--out", tmp_path / "seed6", "--config", out / "config.toml",
                     "--seed", "6")
    assert other_seed.exit_code == 0, other_seed.output
    changed = json.loads((tmp_path / "seed6" / "summary.json").read_text())
    assert changed["mean_position_error_m"] != summary["mean_position_error_m"]


def test_the_time_series_holds_truth_estimates_and_readings(first_run):
    out, _ = first_run
    summary = json.loads((out / "summary.json").read_text())
    with xr.open_dataset(out / "timeseries.nc") as ds:
        assert ds.sizes["time"] == 1201 and ds.sizes["uav"] == 3
        assert ds.sizes["radio_time"] == 600
        assert ds["time"].attrs["units"] == "s"
        np.testing.assert_allclose(ds["time"].values, np.arange(1201) * 0.1)
        np.testing.assert_allclose(ds["radio_time"].values, np.arange(1, 601) * 0.2)
        for prefix in ("truth", "estimate", "dr"):
            for name in ("x_m", "y_m", "heading_rad"):
                variable = ds[f"{prefix}_{name}"]
                assert variable.dims == ("time", "uav")
                assert not np.isnan(variable.values).any()
        for name in ("speed_true_mps", "yaw_rate_true_rps", "speed_measured_mps",
                     "yaw_rate_measured_rps"):
            assert np.isnan(ds[name].values[0]).all() and not np.isnan(ds[name][1:]).any()
        error = np.hypot(ds["estimate_x_m"].values - ds["truth_x_m"].values,
                         ds["estimate_y_m"].values - ds["truth_y_m"].values)
        np.testing.assert_allclose(ds["position_error_m"].values, error, rtol=1e-5, atol=1e-4)
        assert float(error[:, 0].mean()) == pytest.approx(summary["mean_position_error_m"])
        # Flying east at 40..60 m/s for 120 s.
        flown = (ds["truth_x_m"][-1] - ds["truth_x_m"][0]).values
        assert np.all((flown > 40 * 120) & (flown < 60 * 120))
        partner = ds["partner"].values
        assert ds["partner"].dims == ("radio_time", "uav")
        assert np.isnan(ds["range_m"].values[partner == -1]).all()
        assert not np.isnan(ds["range_m"].values[partner >= 0]).any()
        assert not np.isnan(ds["magnetic_nt"].values).any()
        assert ds.attrs["seed"] == 5 and ds.attrs["estimator"] == "dead-reckoning"


def test_the_plots_are_pngs(first_run):
    out, _ = first_run
    for name in ("tracks.png", "error.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 1000, name


def test_output_switches_leave_out_the_time_series_and_plots(tmp_path):
    out = tmp_path / "lean"
    result = run("run", "--out", out, *DEAD_RECKONING, "--set", "scenario.duration_s=30", "--set",
                 "scenario.n_uavs=2", "--set", "output.timeseries=false", "--set",
                 "output.plots=false")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "history.jsonl", "summary.json"]


@pytest.mark.parametrize(("args", "fragments"), [
    (["--set", "scenario.n_uav=3"], ["scenario.n_uav"]),
    (["--set", "sensors.sigma_v_mps=-1"], ["sensors.sigma_v_mps"]),
    (["--set", "sensors.sigma_mag_nt=nan"], ["sensors.sigma_mag_nt"]),
    (["--set", "scenario.n_uavs=abc"], ["scenario.n_uavs", "abc"]),
    (["--set", "sensors.range_rate_hz=3"], ["sensors.range_rate_hz"]),
    (["--set", "scenario.tracked_uav=8"], ["scenario.tracked_uav"]),
    (["--set", "novalue"], ["novalue", "KEY=VALUE"]),
    (["--preset", "nonesuch"], ["nonesuch"]),
    (["--set", "scenario.duration_s=100000"], ["map.path", "scenario.duration_s"]),
    (["--set", "map.path=/no/such/map.nc"], ["/no/such/map.nc"]),
])
def test_bad_settings_exit_2_with_one_line_and_write_nothing(tmp_path, args, fragments):
    out = tmp_path / "out"
    result = run("run", "--out", out, *DEAD_RECKONING, *args)
    assert_user_error(result, *fragments)
    assert not (out / "summary.json").exists()
    assert not out.exists()


def test_a_missing_config_file_is_a_user_error(tmp_path):
    out = tmp_path / "out"
    result = run("run", "--out", out, "--config", tmp_path / "absent.toml")
    assert_user_error(result, "absent.toml", "not found")
    assert not out.exists()


def test_a_bad_config_file_names_the_file_and_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("scenario:\n  n_uavs: 0\n")
    result = run("run", "--out", tmp_path / "out", "--config", path)
    assert_user_error(result, str(path), "scenario.n_uavs")
    assert not (tmp_path / "out").exists()


def test_out_pointing_at_a_file_is_a_user_error(tmp_path):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    result = run("run", "--out", target, *SHORT)
    assert_user_error(result, str(target), "not a folder")
    assert target.read_text() == "not a folder"
    assert not (tmp_path / "summary.json").exists()


def test_a_map_file_smaller_than_the_flight_names_map_path(tmp_path):
    path = synthetic_map(width_km=10, height_km=10, spacing_m=500, cache=False).to_netcdf(
        tmp_path / "small.nc")
    out = tmp_path / "out"
    result = run("run", "--out", out, "--set", f"map.path='{path}'", *SHORT)
    assert_user_error(result, "map.path", "small.nc")
    assert not out.exists()
