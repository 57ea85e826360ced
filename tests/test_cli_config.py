"""``coopnav config show`` lists every key of the resolved config with its value, default,
unit and meaning; ``coopnav config schema`` prints the JSON schema."""

import json

from cli_helpers import assert_user_error, run
from coopnav.config import Config

#: Units the names' suffixes give (the project's rule: units in names).
UNITS = {"scenario.duration_s": "s", "trajectory.lane_spacing_m": "m",
         "trajectory.speed_mean_mps": "m/s", "trajectory.speed_frequency_radps": "rad/s",
         "vehicle.max_steer_deg": "deg", "controller.kd_per_m": "1/m",
         "sensors.sigma_yaw_rate_dps": "deg/s", "sensors.sigma_mag_nt": "nT",
         "sensors.odometry_rate_hz": "Hz", "filter.offset_drift_ntps": "nT/s",
         "scenario.n_uavs": "", "filter.particles": "", "estimator": ""}


def _leaf_keys(data, prefix=""):
    """Dotted keys of a nested dict, an empty dict (a mapping with no entries) as a leaf."""
    keys = []
    for name, value in data.items():
        if isinstance(value, dict) and value:
            keys += _leaf_keys(value, f"{prefix}{name}.")
        else:
            keys.append(f"{prefix}{name}")
    return keys


def _rows(*args):
    result = run("config", "show", "--json", *args)
    assert result.exit_code == 0, result.output
    return {row["key"]: row for row in json.loads(result.stdout)}


def test_show_lists_every_leaf_key_with_its_unit():
    rows = _rows("--preset", "paper")
    assert list(rows) == _leaf_keys(Config().model_dump())
    for key, unit in UNITS.items():
        assert rows[key]["unit"] == unit, key
    for key, row in rows.items():
        last = key.rsplit(".", 1)[-1]
        if last.endswith(("_m", "_s")) and not last.endswith(("_mps", "_dps", "_ntps",
                                                             "_radps", "_per_m")):
            assert row["unit"] == last[-1], key
    assert rows["sensors.sigma_v_mps"]["description"] == "speed white noise"
    assert rows["filter.ekf_noise"]["value"] == "authors"  # the paper preset's own setting


def test_show_gives_the_resolved_value_beside_the_default():
    rows = _rows("--set", "scenario.n_uavs=6", "--set", "map.altitude_m=400")
    assert (rows["scenario.n_uavs"]["value"], rows["scenario.n_uavs"]["default"]) == (6, 8)
    assert rows["map.altitude_m"]["value"] == 400 and rows["map.altitude_m"]["default"] == 305
    assert rows["scenario.duration_s"]["value"] == 300  # the demo, as coopnav run flies


def test_show_prints_a_table_of_key_value_default_unit_description():
    result = run("config", "show", "--preset", "paper")
    assert result.exit_code == 0, result.output
    header, *lines = result.stdout.splitlines()
    assert header.split() == ["key", "value", "default", "unit", "description"]
    (line,) = [line for line in lines if line.startswith("scenario.duration_s ")]
    assert line.split()[:4] == ["scenario.duration_s", "3600", "3600", "s"]
    assert len(lines) == len(_leaf_keys(Config().model_dump()))


def test_show_refuses_a_bad_setting_in_one_line():
    assert_user_error(run("config", "show", "--set", "scenario.n_uavs=0"), "scenario.n_uavs")


def test_schema_is_the_models_json_schema():
    result = run("config", "schema")
    assert result.exit_code == 0, result.output
    schema = json.loads(result.stdout)
    assert schema == Config.model_json_schema()
    assert {"scenario", "sensors", "filter", "faults"} <= set(schema["properties"])
