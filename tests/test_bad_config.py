"""Bad config values, property-based: every numeric field of ``Config`` (found by walking the
models) given negative, zero, NaN, infinite, huge and wrongly typed values, and unknown keys,
by ``--set``, by a TOML file and through the command line. Each one either validates to a
value that keeps the field's declared constraints, or is refused with one line naming the
dotted key; the command line then exits with status 2 and writes nothing."""

from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Any

import annotated_types as at
import hypothesis.strategies as st
import pytest
from hypothesis import HealthCheck, assume, given, settings
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from bad_inputs import tried
from cli_helpers import assert_user_error, run
from coopnav.config import PRESETS, Config, SensorOverride, resolve_config
from coopnav.errors import CoopnavError

#: Settings of the examples that share a temporary-folder fixture (each writes its own file).
FIXTURES = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
#: Where ``sensors.per_uav`` entries are walked: UAV 0 of the demo group.
PER_UAV = "sensors.per_uav.0"


def _walk(model: type[BaseModel], prefix: str = "") -> list[tuple[str, FieldInfo]]:
    """Every leaf field of ``model`` as (dotted key, field), sub-sections walked."""
    leaves = []
    for name, info in model.model_fields.items():
        key = f"{prefix}{name}"
        annotation = info.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            leaves += _walk(annotation, f"{key}.")
        elif key == "sensors.per_uav":
            leaves += _walk(SensorOverride, f"{PER_UAV}.")
        else:
            leaves.append((key, info))
    return leaves


def _number_type(info: FieldInfo) -> type | None:
    """``int`` or ``float`` for a numeric field (``None`` allowed beside it), else ``None``."""
    annotation = info.annotation
    union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    kinds = set(typing.get_args(annotation)) - {type(None)} if union else {annotation}
    if kinds == {int}:
        return int
    if kinds == {float}:
        return float
    return None


LEAVES = _walk(Config)
NUMERIC = [(key, info) for key, info in LEAVES if _number_type(info) is not None]

#: TOML values that a numeric field may refuse: signs, zero, NaN, infinities, huge and tiny
#: magnitudes, 64-bit extremes, and values of other types (strings, lists, tables, booleans,
#: dates).
SPECIAL = [
    "-1", "-0.5", "-1e-9", "0", "0.0", "-0.0", "nan", "+nan", "-nan", "inf", "+inf", "-inf",
    "1e308", "-1e308", "1.7976931348623157e308", "5e-324", "9223372036854775807",
    "-9223372036854775808", "1024", "1025", "90", "1", "0.999999", "true", "false", "'abc'",
    '"12"', "''", "[1, 2]", "[]", "{ a = 1 }", "1979-05-27", "07:32:00",
]


def _toml_float(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


toml_values = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats().map(_toml_float),
    st.integers(-(2**63), 2**63 - 1).map(str),
    st.lists(st.integers(-3, 3), max_size=3).map(str),
    st.text("abcxyz_-", min_size=1, max_size=6).map(lambda s: f"'{s}'"),
)
#: ``--set`` also takes text that is no TOML value: it stays a string.
set_values = st.one_of(toml_values, st.from_regex(r"\A[a-z][a-z0-9]{0,7}\Z"))


def _section_and_leaf(key: str) -> tuple[str, str]:
    section, _, leaf = key.rpartition(".")
    return section, leaf


def assert_names_key(err: CoopnavError, key: str) -> None:
    """One line naming ``key``: in full, or (a check across fields of one section, such as
    "speed_amplitude_mps must be below speed_mean_mps") the section and the field."""
    text = str(err)
    assert text and "\n" not in text and text == text.strip(), text
    section, leaf = _section_and_leaf(key)
    assert key in text or (f"{section}." in text and leaf in text), (key, text)


def assert_keeps_constraints(config: Config, key: str, info: FieldInfo) -> None:
    """The field's value in ``config`` has its declared type and bounds, and is finite."""
    node: Any = config
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, dict) else getattr(node, part)
    if node is None:
        return
    kind = _number_type(info)
    assert type(node) is kind, (key, node)
    assert math.isfinite(node), (key, node)
    for bound in info.metadata:
        if isinstance(bound, at.Ge):
            assert node >= bound.ge, (key, node)
        elif isinstance(bound, at.Gt):
            assert node > bound.gt, (key, node)
        elif isinstance(bound, at.Le):
            assert node <= bound.le, (key, node)
        elif isinstance(bound, at.Lt):
            assert node < bound.lt, (key, node)


def _toml_file(path: Path, key: str, text: str) -> Path:
    """The demo preset's values with ``key = text`` (a file stands for a preset, not beside
    one: --config and --preset are one or the other)."""
    section, leaf = _section_and_leaf(key)
    lines = [] if section else [f"{leaf} = {text}"]
    for name, values in PRESETS["demo"].items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {v!r}" for k, v in values.items() if (name, k) != (section, leaf)]
        if name == section:
            lines.append(f"{leaf} = {text}")
    if section and section not in PRESETS["demo"]:
        lines += [f"[{section}]", f"{leaf} = {text}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_walk_finds_the_numeric_fields():
    keys = {key for key, _ in NUMERIC}
    assert {"scenario.n_uavs", "scenario.duration_s", "sensors.odometry_rate_hz",
            "map.truth.error_std_nt", "filter.particles", f"{PER_UAV}.sigma_v_mps"} <= keys
    assert "estimator" not in keys and "output.plots" not in keys


@settings(max_examples=400, deadline=None)
@given(field=st.sampled_from(NUMERIC), text=set_values)
def test_numeric_set_values_validate_within_bounds_or_name_the_key(field, text):
    tried("config: numeric --set values")
    key, info = field
    try:
        config = resolve_config(None, "demo", [f"{key}={text}"])
    except CoopnavError as err:
        assert_names_key(err, key)
    else:
        assert_keeps_constraints(config, key, info)


@settings(parent=FIXTURES, max_examples=200)
@given(field=st.sampled_from(NUMERIC), text=toml_values)
def test_numeric_values_in_a_toml_file_validate_or_name_file_and_key(tmp_path, field, text):
    tried("config: numeric values in a TOML file")
    key, info = field
    path = _toml_file(tmp_path / "bad.toml", key, text)
    try:
        config = resolve_config(path)
    except CoopnavError as err:
        assert_names_key(err, key)
        assert str(path) in str(err)
    else:
        assert_keeps_constraints(config, key, info)


@settings(max_examples=200, deadline=None)
@given(field=st.sampled_from(LEAVES), text=set_values)
def test_any_field_given_any_value_validates_or_names_the_key(field, text):
    tried("config: any field, any --set value")
    key, info = field
    try:
        config = resolve_config(None, "demo", [f"{key}={text}"])
    except CoopnavError as err:
        assert_names_key(err, key)
    else:
        if _number_type(info) is not None:
            assert_keeps_constraints(config, key, info)


#: The config's sections ('' the top level), the per-UAV entry aside: it has its own test.
sections = st.sampled_from(sorted({_section_and_leaf(key)[0] for key, _ in LEAVES} - {PER_UAV}))
unknown_names = st.from_regex(r"\A[a-z][a-z_]{0,11}\Z").filter(
    lambda name: name not in {leaf for key, _ in LEAVES for leaf in key.split(".")}
)


@settings(parent=FIXTURES, max_examples=150)
@given(section=sections, name=unknown_names, text=toml_values, via_set=st.booleans())
def test_unknown_keys_are_refused_by_name(tmp_path, section, name, text, via_set):
    tried("config: unknown keys")
    key = f"{section}.{name}" if section else name
    with pytest.raises(CoopnavError) as err:
        if via_set:
            resolve_config(None, "demo", [f"{key}={text}"])
        else:
            resolve_config(_toml_file(tmp_path / "extra.toml", key, text))
    assert_names_key(err.value, key)


@settings(max_examples=50, deadline=None)
@given(name=unknown_names, text=toml_values)
def test_unknown_keys_of_a_per_uav_override_are_refused_by_name(name, text):
    tried("config: unknown per-UAV keys")
    with pytest.raises(CoopnavError) as err:
        resolve_config(None, "demo", [f"{PER_UAV}.{name}={text}"])
    assert_names_key(err.value, f"{PER_UAV}.{name}")


def _refused(key: str, text: str) -> bool:
    try:
        resolve_config(None, "demo", [f"{key}={text}"])
    except CoopnavError:
        return True
    return False


def _assert_nothing_written(out: Path) -> None:
    assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())


@settings(parent=FIXTURES, max_examples=60,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])
@given(field=st.sampled_from(NUMERIC), text=toml_values, command=st.sampled_from(["run", "mc"]),
       via_file=st.booleans())
def test_a_refused_value_exits_2_on_one_line_and_writes_nothing(tmp_path_factory, field, text,
                                                                 command, via_file):
    key, _ = field
    assume(_refused(key, text))
    tried(f"config: refused values through coopnav {command}")
    folder = tmp_path_factory.mktemp("out")
    out = folder / "result"
    extra = ["--trials", "2"] if command == "mc" else []
    if via_file:
        given_as = ["--config", _toml_file(folder / "bad.toml", key, text)]
    else:
        given_as = ["--set", f"{key}={text}"]
    result = run(command, *extra, *given_as, "--out", out)
    assert_user_error(result, key.rpartition(".")[2])
    _assert_nothing_written(out)


#: A flight of a second or so, for the values that validate and so fly.
TINY = ["estimator=dead-reckoning", "scenario.n_uavs=2", "scenario.duration_s=20",
        "output.plots=false", "output.timeseries=false"]
#: Values at the edges that a field's bounds may let through: the run must still end.
EXTREMES = ["1e308", "9223372036854775807", "5e-324", "0"]


def _run_extreme(out: Path, key: str, text: str) -> None:
    args = [arg for item in [*TINY, f"{key}={text}"] for arg in ("--set", item)]
    result = run("run", *args, "--out", out)
    assert result.exit_code in (0, 2), (key, text, result.output, result.exception)
    if result.exit_code == 2:
        assert_user_error(result)
        _assert_nothing_written(out)


@settings(parent=FIXTURES, max_examples=12)
@given(field=st.sampled_from(NUMERIC), text=st.sampled_from(EXTREMES))
def test_extreme_values_that_validate_fly_or_exit_2(tmp_path_factory, field, text):
    tried("config: extreme values through coopnav run")
    _run_extreme(tmp_path_factory.mktemp("out") / "result", field[0], text)


@pytest.mark.slow
@pytest.mark.parametrize("text", EXTREMES)
@pytest.mark.parametrize("key", [key for key, _ in NUMERIC])
def test_every_field_at_every_extreme_flies_or_exits_2(tmp_path, key, text):
    _run_extreme(tmp_path / "result", key, text)


@pytest.mark.parametrize(("item", "key"), [
    ("sensors.odometry_rate_hz=1e308", "sensors.odometry_rate_hz"),
    ("sensors.odometry_rate_hz=9223372036854775807", "sensors.odometry_rate_hz"),
    ("filter.particles=9223372036854775807", "filter.particles"),
    ("sensors.range_rate_hz=5e-324", "sensors.range_rate_hz"),
    ("sensors.mag_rate_hz=5e-324", "sensors.mag_rate_hz"),
])
def test_the_extreme_values_that_once_crashed_are_refused(item, key):
    """Found by the tests above: a huge odometry rate overflowed the step count, a huge
    particle count ran out of memory, a tiny ranging or magnetometer rate overflowed the
    check that it divides the odometry rate (OverflowError instead of a one-line error)."""
    with pytest.raises(CoopnavError) as err:
        resolve_config(None, "demo", [item])
    assert_names_key(err.value, key)
