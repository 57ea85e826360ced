"""Config errors as a user meets them: a typo in a file names the file's line and the nearest
known keys, as a typo in ``--set`` does; a file and a preset together are refused; a bad
value given to ``Config`` in Python raises coopnav's own error, on one line; configs and maps
print short."""

from __future__ import annotations

import numpy as np
import pytest

from coopnav.config import Config, FilterConfig, ScenarioConfig, resolve_config
from coopnav.errors import ConfigError, CoopnavError
from coopnav.maps import MagneticMap, default_map

TOML = """\
estimator = "cooperative"

[scenario]
duration_s = 60
n_uav = 3

[filter]
particles = 500
"""

YAML = """\
estimator: cooperative
scenario:
  duration_s: 60
filter:
  particles: 500
  resampeling: systematic
"""


def one_line(err: pytest.ExceptionInfo[CoopnavError]) -> str:
    text = str(err.value)
    assert text and "\n" not in text, text
    return text


def test_a_typo_in_a_toml_file_names_its_line_and_the_nearest_key(tmp_path):
    path = tmp_path / "F.toml"
    path.write_text(TOML)
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert one_line(err) == (f"{path} line 5: scenario.n_uav: unknown key; did you mean "
                             "scenario.n_uavs?")


def test_a_typo_in_a_yaml_file_names_its_line_and_the_nearest_key(tmp_path):
    path = tmp_path / "F.yaml"
    path.write_text(YAML)
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert one_line(err) == (f"{path} line 6: filter.resampeling: unknown key; did you mean "
                             "filter.resampling?")


@pytest.mark.parametrize("name", ["F.toml", "F.yaml"])
def test_a_bad_value_in_a_file_names_its_line(tmp_path, name):
    path = tmp_path / name
    path.write_text(TOML.replace("n_uav", "n_uavs").replace("500", "-5") if name.endswith(
        "toml") else YAML.replace("  resampeling: systematic\n", "").replace("500", "-5"))
    line = 8 if name.endswith("toml") else 5
    with pytest.raises(ConfigError) as err:
        resolve_config(path)
    assert one_line(err).startswith(f"{path} line {line}: filter.particles: ")
    assert err.value.key == "filter.particles" and "-5" in err.value.problem


def test_a_bad_set_value_is_located_at_the_set_not_the_file(tmp_path):
    path = tmp_path / "F.toml"
    path.write_text(TOML.replace("n_uav", "n_uavs"))
    with pytest.raises(CoopnavError) as err:
        resolve_config(path, None, ["filter.particles=0"])
    assert one_line(err).startswith("--set: filter.particles: ")


def test_array_entries_and_unknown_keys_without_a_near_one(tmp_path):
    path = tmp_path / "F.toml"
    path.write_text("[scenario]\nn_uavs = 4\n\n[[faults.uav_loss]]\nuav = 1\ntime_s = 5\n\n"
                    "[[faults.uav_loss]]\nuav = 2\ntime_s = -5\n")
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert one_line(err).startswith(f"{path} line 10: faults.uav_loss.1.time_s: ")
    path.write_text("[comms]\nzzz = 1\n")
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert one_line(err) == (f"{path} line 2: comms.zzz: unknown key; known here: schedule, "
                             "matchings, loss_probability, silence_timeout_s")


def test_a_file_and_a_preset_together_are_refused(tmp_path):
    path = tmp_path / "F.toml"
    path.write_text("[scenario]\nn_uavs = 4\n")
    with pytest.raises(CoopnavError) as err:
        resolve_config(path, "demo")
    text = one_line(err)
    assert "--config" in text and "--preset" in text and "use one" in text
    assert "put the preset's values in the file (demo: scenario.n_uavs = 4, " in text


def test_building_a_config_with_a_bad_value_raises_coopnavs_error():
    with pytest.raises(CoopnavError) as err:
        Config(scenario={"n_uavs": 0})
    assert one_line(err).startswith("Config: scenario.n_uavs: ")
    with pytest.raises(CoopnavError) as err:
        Config.model_validate({"scenario": {"n_uavs": 2, "tracked_uav": 3}})
    assert one_line(err).startswith("Config: scenario.tracked_uav: ")
    with pytest.raises(CoopnavError) as err:
        Config(filter=FilterConfig(particles=10), scenario={"n_uav": 2})
    assert one_line(err) == "Config: scenario.n_uav: unknown key; did you mean scenario.n_uavs?"
    with pytest.raises(ConfigError) as err:
        ScenarioConfig(duration_s=float("nan"))
    assert one_line(err).startswith("ScenarioConfig: duration_s: ")
    # A ValueError still, as pydantic's ValidationError was.
    assert isinstance(err.value, ValueError)


def test_configs_print_short_naming_what_differs():
    assert repr(Config()) == ("Config(n_uavs=8, duration_s=3600, estimator=cooperative, "
                              "particles=10000, map=synthetic; the defaults elsewhere)")
    config = resolve_config(None, "demo", ["map.altitude_m=400", "filter.backend=numpy",
                                           "comms.loss_probability=0.1"])
    text = repr(config)
    assert len(text) < 300, text
    assert text.startswith("Config(n_uavs=4, duration_s=300, ")
    assert "6 keys differ from the defaults: scenario.n_uavs, " in text
    assert repr(config.filter) == "FilterConfig(particles=2000, backend='numpy')"


def test_maps_print_short_naming_source_and_shape():
    nav = default_map(altitude_m=305)
    text = repr(nav)
    assert len(text) < 300 and "anomaly" not in text, text
    assert "source='synthetic(" in text and "shape=(401, 1501)" in text
    assert "extent_km=(300 x 80)" in text and "altitude_m=305" in text
    holes = np.ones((3, 4))
    holes[0, :2] = np.nan
    small = MagneticMap(holes, np.arange(4.0) * 50, np.arange(3.0) * 50, 100.0, source="f.gxf")
    assert repr(small) == ("MagneticMap(source='f.gxf', shape=(3, 4), spacing_m=(50, 50), "
                           "extent_km=(0.15 x 0.1), altitude_m=100, nan_fraction=0.167)")


def test_a_multi_line_array_is_no_table_header(tmp_path):
    path = tmp_path / "F.toml"
    path.write_text('[comms]  # the radio\nschedule = "custom"\nmatchings = [\n'
                    '  [[0, 1], [2, 3]],\n  [[1, 2]]\n]\nloss_probability = 2\n')
    with pytest.raises(CoopnavError) as err:
        resolve_config(path)
    assert one_line(err).startswith(f"{path} line 7: comms.loss_probability: ")
