"""Scenario configuration: the paper's defaults, files, --set overrides, round trips, and
one-line errors naming the dotted key."""

from __future__ import annotations

import math
from pathlib import Path

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from coopnav.config import (
    PRESETS,
    Config,
    config_to_toml,
    parse_override,
    resolve_config,
    validate_config,
)
from coopnav.errors import CoopnavError
from coopnav.maps import synthetic_map
from coopnav.simulation import run_trial
from coopnav.world import build_world


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


def assert_one_line_naming(err: pytest.ExceptionInfo[CoopnavError], *fragments: str) -> None:
    text = str(err.value)
    assert "\n" not in text and text.strip() == text and text
    for fragment in fragments:
        assert fragment in text, text


#: ARCHITECTURE.md's key table with the paper's values.
PAPER = {
    "scenario.n_uavs": 8, "scenario.duration_s": 3600.0, "scenario.tracked_uav": 0,
    "sensors.sigma_v_mps": 0.3, "sensors.sigma_yaw_rate_dps": 0.005,
    "sensors.bias_fraction": 0.1, "sensors.sigma_range_m": 1.0, "sensors.sigma_mag_nt": 10.0,
    "comms.schedule": "paper", "filter.particles": 10000, "filter.mode": "per-vehicle",
    "map.path": None, "map.altitude_m": 305.0,
}


def dotted(config: Config, key: str):
    value = config
    for part in key.split("."):
        value = getattr(value, part)
    return value


def test_defaults_and_the_paper_preset_are_the_papers_values():
    for config in (Config(), resolve_config(), resolve_config(preset="paper")):
        for key, value in PAPER.items():
            assert dotted(config, key) == value, key
        # docs/method.md section 5 and the authors' code.
        assert config.vehicle.wheelbase_m == 15.0
        assert (config.controller.kd_per_m, config.controller.kh) == (0.0005, 1.0)
        assert (config.sensors.odometry_rate_hz, config.sensors.range_rate_hz,
                config.sensors.mag_rate_hz) == (10.0, 5.0, 5.0)
        assert config.trajectory.lane_spacing_m == 1000.0
        assert (config.trajectory.speed_mean_mps, config.trajectory.speed_amplitude_mps,
                config.trajectory.speed_frequency_radps) == (50.0, 10.0, 0.05)
        assert config.trajectory.start_sigma_m == 1.0
    assert "paper" in PRESETS
    # The paper's particle filter leaves the odometry's biases to ten times its noise (the
    # authors' code); coopnav's estimates them, moves with twice the noise, and keeps a
    # tenth of its particles on the authors' ten times for an error it is not told of.
    paper = resolve_config(preset="paper").filter
    assert (paper.ekf_noise, paper.odometry_biases, paper.process_noise_scale,
            paper.wide_noise_share) == ("authors", "none", 10.0, 0.0)
    default = Config().filter
    assert (default.ekf_noise, default.odometry_biases, default.process_noise_scale,
            default.wide_noise_share, default.wide_noise_scale) == (
        "consistent", "estimated", 2.0, 0.1, 10.0)


@pytest.mark.parametrize(("item", "key", "expected"), [
    ("scenario.n_uavs=4", "scenario.n_uavs", 4),
    ("scenario.duration_s=120", "scenario.duration_s", 120.0),
    ("scenario.duration_s=1.5e3", "scenario.duration_s", 1500.0),
    ("scenario.tracked_uav=7", "scenario.tracked_uav", 7),
    ("estimator=dead-reckoning", "estimator", "dead-reckoning"),
    ("estimator='dead-reckoning'", "estimator", "dead-reckoning"),
    ("sensors.sigma_v_mps=0.5", "sensors.sigma_v_mps", 0.5),
    ("sensors.sigma_yaw_rate_dps=0.01", "sensors.sigma_yaw_rate_dps", 0.01),
    ("sensors.bias_fraction=0", "sensors.bias_fraction", 0.0),
    ("sensors.sigma_range_m=2.5", "sensors.sigma_range_m", 2.5),
    ("sensors.sigma_mag_nt=3", "sensors.sigma_mag_nt", 3.0),
    ("comms.schedule=knodel", "comms.schedule", "knodel"),
    ('comms.schedule="full"', "comms.schedule", "full"),
    ("filter.particles=500", "filter.particles", 500),
    ("filter.mode=tracked", "filter.mode", "tracked"),
    ("map.path=/data/maps/kansas.nc", "map.path", Path("/data/maps/kansas.nc")),
    ("map.altitude_m=400", "map.altitude_m", 400.0),
    ("map.truth.error_std_nt=2", "map.truth.error_std_nt", 2.0),
    (" sensors.per_uav.3.sigma_v_mps = 0.9 ", "sensors.per_uav", {3: 0.9}),
])
def test_set_overrides_each_key_of_the_table(item, key, expected):
    config = resolve_config(overrides=[item])
    got = dotted(config, key)
    if key == "sensors.per_uav":
        got = {k: v.sigma_v_mps for k, v in got.items()}
    assert got == expected
    assert type(got) is type(expected)
    # Everything else keeps its default.
    for other, value in PAPER.items():
        if other != key:
            assert dotted(config, other) == value


def test_set_values_are_toml_values():
    assert parse_override("a.b=[1, 2]") == ("a.b", [1, 2])
    assert parse_override("a={x=1}") == ("a", {"x": 1})
    assert parse_override("a=true") == ("a", True)
    assert parse_override("a=word") == ("a", "word")
    assert parse_override("a='quoted'") == ("a", "quoted")
    assert parse_override("a = 1e3") == ("a", 1000.0)
    config = resolve_config(overrides=[
        "scenario.n_uavs=4", 'comms.schedule="custom"',
        "comms.matchings=[[[0, 1], [2, 3]], [[1, 2]], [[0, 3]]]",
        "sensors.per_uav={1={sigma_range_m=3.0}, 2={bias_fraction=0.5}}"])
    assert config.comms.matchings == [[(0, 1), (2, 3)], [(1, 2)], [(0, 3)]]
    assert config.sensors.for_uav(1).sigma_range_m == 3.0
    assert config.sensors.for_uav(2).bias_fraction == 0.5
    assert config.sensors.for_uav(0) == config.sensors.for_uav(3)


def test_later_sources_win_preset_or_file_then_set(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[scenario]\nn_uavs = 5\nduration_s = 100\n")
    config = resolve_config(path, None, ["scenario.duration_s=50", "scenario.duration_s=60"])
    assert (config.scenario.n_uavs, config.scenario.duration_s) == (5, 60.0)
    config = resolve_config(None, "demo", ["scenario.duration_s=50", "scenario.duration_s=60"])
    assert (config.scenario.n_uavs, config.scenario.duration_s) == (4, 60.0)


def test_overrides_never_write_into_a_preset(monkeypatch, tmp_path):
    monkeypatch.setitem(PRESETS, "nested", {"scenario": {"n_uavs": 4}, "map": {"truth": {}}})
    first = resolve_config(None, "nested", ["scenario.tracked_uav=3", "map.truth.error_std_nt=2",
                                            "sensors.sigma_mag_nt=1", "sensors.sigma_v_mps=0.7"])
    assert (first.scenario.n_uavs, first.scenario.tracked_uav) == (4, 3)
    assert PRESETS["nested"] == {"scenario": {"n_uavs": 4}, "map": {"truth": {}}}
    again = resolve_config(preset="nested")
    assert (again.scenario.tracked_uav, again.map.truth.error_std_nt) == (0, 0.0)
    assert again.sensors.sigma_v_mps == 0.3


def test_toml_and_yaml_files_give_the_same_config(tmp_path):
    toml = tmp_path / "scenario.toml"
    toml.write_text(
        'estimator = "dead-reckoning"\n[scenario]\nn_uavs = 4\nduration_s = 600.0\n'
        '[sensors]\nsigma_v_mps = 0.2\nrange_rate_hz = 10.0\nmag_rate_hz = 2.5\n'
        '[sensors.per_uav.2]\nsigma_mag_nt = 4.0\n[comms]\nschedule = "knodel"\n'
        'loss_probability = 0.1\n[map]\naltitude_m = 500\n[map.truth]\nkind = "error-field"\n'
        'error_std_nt = 3.0\n')
    yaml = tmp_path / "scenario.yaml"
    yaml.write_text(
        "estimator: dead-reckoning\nscenario:\n  n_uavs: 4\n  duration_s: 600.0\n"
        "sensors:\n  sigma_v_mps: 0.2\n  range_rate_hz: 10.0\n  mag_rate_hz: 2.5\n"
        "  per_uav:\n    2:\n      sigma_mag_nt: 4.0\ncomms:\n  schedule: knodel\n"
        "  loss_probability: 0.1\nmap:\n  altitude_m: 500\n  truth:\n    kind: error-field\n"
        "    error_std_nt: 3.0\n")
    from_toml, from_yaml = resolve_config(toml), resolve_config(yaml)
    assert from_toml == from_yaml
    assert from_toml.scenario.n_uavs == 4 and from_toml.sensors.mag_rate_hz == 2.5
    assert from_toml.sensors.for_uav(2).sigma_mag_nt == 4.0
    assert from_toml.map.truth.kind == "error-field"
    assert from_toml.comms.loss_probability == 0.1
    yml = tmp_path / "scenario.yml"
    yml.write_text(yaml.read_text())
    assert resolve_config(yml) == from_toml
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert resolve_config(empty) == Config()


def rich_config() -> Config:
    return resolve_config(overrides=[
        "scenario.n_uavs=6", "scenario.duration_s=123.4", "scenario.tracked_uav=5",
        "trajectory.lane_spacing_m=750", "trajectory.speed_frequency_radps=0.0333",
        "vehicle.wheelbase_m=12.5", "controller.kd_per_m=0.0007", "controller.kh=1.3",
        "sensors.sigma_yaw_rate_dps=0.0123", "sensors.per_uav.0.sigma_v_mps=0.45",
        "sensors.per_uav.4.bias_fraction=0.3", 'comms.schedule="custom"',
        "comms.matchings=[[[0, 1], [2, 3], [4, 5]], [[1, 2], [3, 4]], [[0, 5]]]",
        "comms.loss_probability=0.05", "map.path=maps/some map.nc", "map.altitude_m=450",
        "map.truth.kind=error-field", "map.truth.error_std_nt=7.5",
        "map.truth.error_correlation_m=1500", "filter.particles=2000", "filter.mode=tracked",
        "output.plots=false",
    ])


@pytest.mark.parametrize("config", [Config(), rich_config()], ids=["default", "rich"])
def test_config_to_toml_round_trips(tmp_path, config):
    path = tmp_path / "config.toml"
    path.write_text(config_to_toml(config))
    again = resolve_config(path)
    assert again == config
    assert config_to_toml(again) == config_to_toml(config)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sigma=st.floats(0.0, 1e6), duration=st.floats(1e-3, 1e7, exclude_min=True),
       n=st.integers(1, 1024), fraction=st.floats(0.0, 10.0))
def test_round_trip_keeps_every_float_exactly(tmp_path, sigma, duration, n, fraction):
    config = validate_config({"scenario": {"n_uavs": n, "duration_s": duration},
                              "sensors": {"sigma_range_m": sigma, "bias_fraction": fraction}})
    path = tmp_path / "c.toml"
    path.write_text(config_to_toml(config))
    again = resolve_config(path)
    assert again == config
    assert again.scenario.duration_s == duration and again.sensors.sigma_range_m == sigma


@pytest.mark.parametrize(("overrides", "fragments"), [
    (["scenario.n_uavs=0"], ["scenario.n_uavs"]),
    (["scenario.n_uavs=-3"], ["scenario.n_uavs"]),
    (["scenario.n_uavs=2.5"], ["scenario.n_uavs"]),
    (["scenario.n_uavs=abc"], ["scenario.n_uavs", "abc"]),
    (["scenario.n_uavs='8'x"], ["scenario.n_uavs"]),
    (["scenario.n_uavs=true"], ["scenario.n_uavs"]),
    (["scenario.n_uavs=[8]"], ["scenario.n_uavs"]),
    (["scenario.duration_s=0"], ["scenario.duration_s"]),
    (["scenario.duration_s=-60"], ["scenario.duration_s"]),
    (["scenario.duration_s=nan"], ["scenario.duration_s"]),
    (["scenario.duration_s=inf"], ["scenario.duration_s"]),
    (["scenario.duration_s=1e999"], ["scenario.duration_s"]),
    (["scenario.duration_s=sixty"], ["scenario.duration_s", "sixty"]),
    (["sensors.sigma_v_mps=-0.1"], ["sensors.sigma_v_mps"]),
    (["sensors.sigma_v_mps=nan"], ["sensors.sigma_v_mps"]),
    (["sensors.sigma_yaw_rate_dps=-inf"], ["sensors.sigma_yaw_rate_dps"]),
    (["sensors.sigma_range_m=-1"], ["sensors.sigma_range_m"]),
    (["sensors.sigma_mag_nt=nan"], ["sensors.sigma_mag_nt"]),
    (["sensors.sigma_mag_nt=false"], ["sensors.sigma_mag_nt"]),
    (["sensors.bias_fraction=-0.1"], ["sensors.bias_fraction"]),
    (["sensors.per_uav.1.sigma_v_mps=-1"], ["sensors.per_uav.1.sigma_v_mps"]),
    (["sensors.per_uav.1.sigma_v_mps=nan"], ["sensors.per_uav.1.sigma_v_mps"]),
    (["sensors.per_uav.1.sigma_vv=1"], ["sensors.per_uav.1.sigma_vv"]),
    (["sensors.per_uav.8.sigma_v_mps=1"], ["sensors.per_uav", "8"]),
    (["scenario.n_uavs=2", "sensors.per_uav.2.sigma_v_mps=1"], ["sensors.per_uav", "2"]),
    (["sensors.per_uav.-1.sigma_v_mps=1"], ["sensors.per_uav", "-1"]),
    (["sensors.range_rate_hz=3"], ["sensors.range_rate_hz"]),
    (["sensors.mag_rate_hz=4"], ["sensors.mag_rate_hz"]),
    (["sensors.odometry_rate_hz=2"], ["sensors.range_rate_hz"]),
    (["sensors.mag_rate_hz=10", "sensors.range_rate_hz=5"], ["sensors.mag_rate_hz"]),
    (["sensors.odometry_rate_hz=0"], ["sensors.odometry_rate_hz"]),
    (["scenario.tracked_uav=8"], ["scenario.tracked_uav"]),
    (["scenario.n_uavs=3", "scenario.tracked_uav=3"], ["scenario.tracked_uav"]),
    (["scenario.tracked_uav=-1"], ["scenario.tracked_uav"]),
    (["comms.schedule=custom"], ["comms.matchings"]),
    (["comms.schedule=ring"], ["comms.schedule", "ring"]),
    (["comms.matchings=[[[0, 1]]]"], ["comms.matchings"]),
    (["comms.loss_probability=1"], ["comms.loss_probability"]),
    (["trajectory.speed_amplitude_mps=50"], ["trajectory.speed_amplitude_mps"]),
    (["vehicle.max_steer_deg=90"], ["vehicle.max_steer_deg"]),
    (["vehicle.wheelbase_m=0"], ["vehicle.wheelbase_m"]),
    (["filter.particles=0"], ["filter.particles"]),
    (["filter.mode=all"], ["filter.mode"]),
    (["map.truth.kind=file"], ["map.truth.path"]),
    (["map.altitude_m=-5"], ["map.altitude_m"]),
    (["estimator=kalman"], ["estimator"]),
    (["frobnicate=1"], ["frobnicate"]),
    (["scenario.n_uav=4"], ["scenario.n_uav"]),
    (["map.truth.kindness=1"], ["map.truth.kindness"]),
    (["scenario.n_uavs.x=1"], ["scenario.n_uavs"]),
    (["scenario=4"], ["scenario"]),
    (["scenario.n_uavs"], ["scenario.n_uavs", "KEY=VALUE"]),
    (["=4"], ["KEY=VALUE"]),
])
def test_bad_values_are_one_line_naming_the_dotted_key(overrides, fragments):
    with pytest.raises(CoopnavError) as err:
        resolve_config(overrides=overrides)
    assert_one_line_naming(err, *fragments)


@pytest.mark.parametrize(("text", "fragments"), [
    ("frobnicate = 1\n", ["frobnicate"]),
    ("[scenario]\nn_uavs = 4\ncolour = 'red'\n", ["scenario.colour"]),
    ("[map.truth]\nstd = 1\n", ["map.truth.std"]),
    ("[sensors]\nsigma_v_mps = nan\n", ["sensors.sigma_v_mps"]),
    ("[sensors]\nsigma_v_mps = -inf\n", ["sensors.sigma_v_mps"]),
    ("[scenario]\nn_uavs = 'abc'\n", ["scenario.n_uavs", "abc"]),
    ("[scenario\nn_uavs = 4\n", ["not valid TOML"]),
    ("scenario = 4\n", ["scenario"]),
])
def test_bad_toml_files_name_the_file_and_the_key(tmp_path, text, fragments):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert_one_line_naming(err, str(path), *fragments)


@pytest.mark.parametrize(("name", "text", "fragments"), [
    ("list.yaml", "- 1\n- 2\n", ["mapping"]),
    ("bad.yaml", "scenario: [1, 2\n", ["not valid YAML"]),
    ("extra.yaml", "scenario:\n  n_uavs: 4\n  wings: 2\n", ["scenario.wings"]),
    ("neg.yml", "sensors:\n  sigma_range_m: -1\n", ["sensors.sigma_range_m"]),
    ("s.json", "{}", [".toml, .yaml or .yml"]),
])
def test_bad_yaml_and_other_files_name_the_file(tmp_path, name, text, fragments):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert_one_line_naming(err, str(path), *fragments)


def test_missing_file_and_unknown_preset(tmp_path):
    with pytest.raises(CoopnavError) as err:
        resolve_config(tmp_path / "nope.toml")
    assert_one_line_naming(err, "nope.toml", "not found")
    with pytest.raises(CoopnavError) as err:
        resolve_config(preset="papers")
    assert_one_line_naming(err, "papers", "paper")


def test_a_map_smaller_than_the_flight_names_map_path(tmp_path):
    config = resolve_config(overrides=["scenario.n_uavs=2", "scenario.duration_s=600"])
    small = synthetic_map(width_km=20, height_km=10, spacing_m=500)
    with pytest.raises(CoopnavError) as err:
        build_world(config, small, np.random.default_rng(0))
    assert_one_line_naming(err, "map.path", "scenario.duration_s")
    with pytest.raises(CoopnavError) as err:
        run_trial(config, 0, small)
    assert_one_line_naming(err, "map.path")
    # Too narrow for the lanes: 8 lanes 1 km apart need 7 km plus the margins.
    narrow = synthetic_map(width_km=60, height_km=8, spacing_m=500)
    wide_group = resolve_config(overrides=["scenario.duration_s=600"])
    with pytest.raises(CoopnavError) as err:
        build_world(wide_group, narrow, np.random.default_rng(0))
    assert_one_line_naming(err, "map.path")
    build_world(config, narrow, np.random.default_rng(0))  # two lanes fit
    # A huge duration is refused as a map problem, not an overflow.
    with pytest.raises(CoopnavError) as err:
        run_trial(resolve_config(overrides=["scenario.duration_s=1e308"]), 0, narrow)
    assert_one_line_naming(err, "map.path")


def test_a_truth_map_smaller_than_the_flight_names_map_truth(tmp_path):
    small = synthetic_map(width_km=10, height_km=10, spacing_m=500)
    path = small.to_netcdf(tmp_path / "truth.nc")
    config = resolve_config(overrides=["scenario.n_uavs=2", "scenario.duration_s=300",
                                       "map.truth.kind=file", f"map.truth.path='{path}'"])
    navigation = synthetic_map(width_km=30, height_km=10, spacing_m=500)
    with pytest.raises(CoopnavError) as err:
        build_world(config, navigation, np.random.default_rng(0))
    assert_one_line_naming(err, "map.truth")


#: Keys with numeric values and what they accept: (key, is_int, low, low_inclusive, high, high_incl)
NUMERIC_KEYS = [
    ("scenario.n_uavs", True, 1, True, 1024, True),
    ("scenario.duration_s", False, 0.0, False, math.inf, False),
    ("sensors.sigma_v_mps", False, 0.0, True, math.inf, False),
    ("sensors.sigma_yaw_rate_dps", False, 0.0, True, math.inf, False),
    ("sensors.sigma_mag_nt", False, 0.0, True, math.inf, False),
    ("sensors.per_uav.0.sigma_range_m", False, 0.0, True, math.inf, False),
    ("comms.loss_probability", False, 0.0, True, 1.0, False),
    ("vehicle.max_steer_deg", False, 0.0, False, 90.0, False),
    ("filter.particles", True, 1, True, 1_000_000, True),
    ("map.altitude_m", False, 0.0, True, math.inf, False),
]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e308, -1e308, 0.5, 89.99, 90.0, 1024.0]),
    st.integers(-(2**70), 2**70),
)


@settings(max_examples=300, deadline=None)
@given(spec=st.sampled_from(NUMERIC_KEYS), value=numbers, via_set=st.booleans())
def test_numeric_values_validate_or_raise_a_one_line_error(spec, value, via_set):
    key, is_int, low, low_in, high, high_in = spec
    try:
        if via_set:
            config = resolve_config(overrides=[f"{key}={value!r}"])
        else:
            data: dict = {}
            node = data
            *sections, leaf = key.split(".")
            for section in sections:
                node = node.setdefault(section, {})
            node[leaf] = value
            config = validate_config(data)
    except CoopnavError as err:
        text = str(err)
        assert "\n" not in text
        assert key in text, text
        accepted = False
    else:
        accepted = True
        got = dotted(config, key) if "per_uav" not in key \
            else config.sensors.for_uav(0).sigma_range_m
        assert math.isfinite(got)
        assert got == (value if is_int else float(value))
    value = float(value)
    in_range = (math.isfinite(value) and (value > low or (low_in and value == low))
                and (value < high or (high_in and value == high))
                and (not is_int or value == int(value)))
    if is_int and abs(value) >= 2**53:
        return  # beyond exact floats, int parsing is pydantic's business: either way is fine
    assert accepted == in_range, (key, value)
