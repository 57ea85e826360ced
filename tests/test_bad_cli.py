"""Bad command-line arguments, property-based: random option values for ``run``, ``mc``,
``reproduce``, ``map info/upward/synth`` and ``comms table`` (negative counts, zero workers,
bad seeds, non-numeric numbers, unknown names, missing files, outputs in missing folders).
Each command either succeeds or exits with status 2: one line for coopnav's own errors (click's
usage errors, also status 2, have their usage box); never a traceback (status 1)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import hypothesis.strategies as st
import pytest
from hypothesis import HealthCheck, given, settings

from bad_inputs import tried
from cli_helpers import assert_user_error, run

#: A flight of a second or so: the runs that succeed stay cheap.
TINY = ["--set", "estimator=dead-reckoning", "--set", "scenario.n_uavs=2",
        "--set", "scenario.duration_s=20", "--set", "output.plots=false",
        "--set", "output.timeseries=false"]

settings.register_profile("bad-cli", deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

words = st.text("abcxyz-_", min_size=1, max_size=8)
#: Integers an option may refuse (none of them 0 <= n <= 1 only where a count needs 1).
bad_counts = st.sampled_from(["-1", "0", "-99999999999999999999999", "99999999999999999999999",
                              "1.5", "abc", "", "nan", "1e3", "0x10", " "])
bad_seeds = st.sampled_from(["-1", "-9223372036854775809", "99999999999999999999999", "1.5",
                             "abc", "", "nan"])
#: Numbers that no positive length, duration or height accepts.
bad_numbers = st.sampled_from(["-1", "0", "-0", "nan", "inf", "-inf", "1e308", "-1e308", "abc",
                               "", "1,5", "--"])
schedulers = st.sampled_from(["", "nonsense", "foo://x:1", "tcp://", "tcp://:", "inproc://"])
PATH_KINDS = ("missing", "folder", "empty", "noise", "missing-folder")


def _fresh(tmp_path: Path) -> Path:
    """A new folder for one example (``tmp_path`` is shared by all examples of a test)."""
    return Path(tempfile.mkdtemp(dir=tmp_path))


def _path(tmp_path: Path, kind: str, suffix: str) -> Path:
    """A path a user might mistype: absent, a folder, an empty or binary file, or inside a
    folder that does not exist."""
    path = tmp_path / f"{kind}{suffix}"
    if kind == "folder":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "noise":
        path.write_bytes(b"\x00\xff\x13garbage\x89HDF" * 20)
    elif kind == "missing-folder":
        path = tmp_path / "no" / "such" / f"folder{suffix}"
    return path


def check(result, *fragments: str) -> None:
    """Status 0, or 2 with one line (coopnav) or click's usage box; never a traceback."""
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output
    if result.exit_code == 2 and "Usage:" not in result.stderr:
        assert_user_error(result, *fragments)


def _assert_nothing_written(out: Path) -> None:
    assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())


def _options(data, table: dict[str, st.SearchStrategy[str]], at_least: int = 1) -> list[str]:
    names = data.draw(st.lists(st.sampled_from(sorted(table)), min_size=at_least, max_size=3,
                               unique=True), label="options")
    args: list[str] = []
    for name in names:
        args += [name, data.draw(table[name], label=name)]
    return args


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_run_with_bad_options(tmp_path, data):
    tried("cli: coopnav run")
    tmp_path = _fresh(tmp_path)
    kind = data.draw(st.sampled_from(PATH_KINDS), label="config")
    table = {
        "--seed": bad_seeds,
        "--preset": words,
        "--config": st.just(str(_path(tmp_path, kind, ".toml"))),
        "--set": st.sampled_from(["scenario.n_uavs=0", "frobnicate=1", "scenario=4", "=",
                                  "sensors.sigma_v_mps=-1", "filter.particles=1e308",
                                  "map.path='missing.nc'", "comms.schedule=ring"]),
    }
    out = tmp_path / "out"
    result = run("run", *TINY, *_options(data, table), "--out", out)
    check(result)
    if result.exit_code == 2:
        _assert_nothing_written(out)


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_mc_with_bad_options(tmp_path, data):
    tried("cli: coopnav mc")
    tmp_path = _fresh(tmp_path)
    table = {
        "--trials": bad_counts,
        "--workers": bad_counts,
        "--seed": bad_seeds,
        "--scheduler": schedulers,
        "--cluster": words,
        "--preset": words,
    }
    out = tmp_path / "batch"
    result = run("mc", "--trials", "1", "--workers", "1", *TINY, *_options(data, table),
                 "--out", out)
    check(result)
    if result.exit_code == 2:
        _assert_nothing_written(out)


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_reproduce_with_bad_options(tmp_path, data):
    tried("cli: coopnav reproduce")
    tmp_path = _fresh(tmp_path)
    name = data.draw(st.one_of(st.sampled_from(["faults", "group-size", "all"]), words),
                     label="study")
    table = {
        "--trials": bad_counts,
        "--duration": bad_numbers,
        "--particles": bad_counts,
        "--case": words,
        "--seed": bad_seeds,
        "--workers": bad_counts,
        "--scheduler": schedulers,
    }
    out = data.draw(st.sampled_from(["out", "file", "missing-folder"]), label="out")
    folder = {"out": tmp_path / "study", "file": tmp_path / "file.txt",
              "missing-folder": tmp_path / "no" / "such" / "study"}[out]
    if out == "file":
        folder.write_text("not a folder")
    check(run("reproduce", name, *_options(data, table), "--out", folder))


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_map_info_with_bad_paths_and_formats(tmp_path, data):
    tried("cli: coopnav map info")
    tmp_path = _fresh(tmp_path)
    kind = data.draw(st.sampled_from(PATH_KINDS), label="path")
    suffix = data.draw(st.sampled_from([".nc", ".h5", ".tif", ".gxf", ".xyz", ".mat", ""]))
    path = _path(tmp_path, kind, suffix)
    extra = data.draw(st.sampled_from([[], ["--json"], ["--format", "netcdf"], ["--format", "zzz"],
                                       ["--format", ""]]), label="options")
    result = run("map", "info", path, *extra)
    assert result.exit_code == 2, result.output
    check(result)


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_map_upward_with_bad_options(kansas_dir, tmp_path, data):
    tried("cli: coopnav map upward")
    tmp_path = _fresh(tmp_path)
    source = data.draw(st.sampled_from(["kansas", *PATH_KINDS]), label="path")
    path = kansas_dir / "map.h5" if source == "kansas" else _path(tmp_path, source, ".h5")
    out = data.draw(st.sampled_from(["up.nc", "up.png", "no/such/up.nc", ""]), label="out")
    table = {
        "--by": st.one_of(bad_numbers, st.just("10")),
        "--to": st.one_of(bad_numbers, st.just("400")),
        "--pad": st.one_of(words, st.sampled_from(["none", "zero", "edge", "reflect"])),
        "--altitude-m": bad_numbers,
        "--format": st.one_of(words, st.just("magnav-h5")),
    }
    check(run("map", "upward", path, tmp_path / out, *_options(data, table, at_least=0)))


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_map_synth_with_bad_options(tmp_path, data):
    tried("cli: coopnav map synth")
    tmp_path = _fresh(tmp_path)
    out = data.draw(st.sampled_from(["s.nc", "s.png", "no/such/s.nc", "s"]), label="out")
    table = {name: bad_numbers for name in ("--width-km", "--height-km", "--spacing-m",
                                            "--std-nt", "--altitude-m", "--beta", "--depth-m")}
    table["--seed"] = bad_seeds
    small = ["--width-km", "20", "--height-km", "20", "--spacing-m", "500"]
    check(run("map", "synth", tmp_path / out, *small, *_options(data, table)))


@settings(parent=settings.get_profile("bad-cli"), max_examples=40)
@given(data=st.data())
def test_comms_table_with_bad_options(tmp_path, data):
    tried("cli: coopnav comms table")
    tmp_path = _fresh(tmp_path)
    table = {
        "--sizes": st.one_of(words, st.sampled_from(
            ["0", "-3", "5-2", "1-99999999999999999999999", "1025", "2,,3", "", "3-", "-"])),
        "--schedule": st.one_of(words, st.sampled_from(["custom", "all", "paper"])),
        "--loss": bad_numbers,
        "--seed": bad_seeds,
        "--steps": bad_counts,
        "--plot": st.sampled_from([str(tmp_path / "a.txt"), str(tmp_path / "no/such/a.png")]),
    }
    check(run("comms", "table", "--sizes", "3", *_options(data, table)))


@pytest.mark.parametrize(("args", "fragments"), [
    (["mc", "--trials", "99999999999999999999999"], ["--trials", "1,000,000"]),
    (["mc", "--trials", "1", "--workers", "99999999999999999999999"], ["--workers"]),
    (["mc", "--trials", "1", "--scheduler", ""], ["--scheduler"]),
    (["mc", "--trials", "1", "--scheduler", "nonsense"], ["--scheduler nonsense"]),
    (["run", "--seed", "-1"], ["--seed -1"]),
])
def test_the_bad_arguments_that_once_crashed(tmp_path, args, fragments):
    out = tmp_path / "out"
    result = run(*args, *TINY, "--out", out)
    assert_user_error(result, *fragments)
    _assert_nothing_written(out)


@pytest.mark.parametrize("address", ["nonsense", "foo://x:1", "tcp://:"])
def test_a_bad_scheduler_address_leaves_dask_working(tmp_path, address):
    """Found by the tests above: a Client that failed on a bad address stayed dask's default
    scheduler, and every later dask computation in the process failed."""
    import dask.array

    assert_user_error(run("mc", "--trials", "1", "--scheduler", address, *TINY, "--out",
                          tmp_path / "out"), "--scheduler", "tcp://HOST:PORT")
    assert dask.array.ones(3).sum().compute() == 3


@pytest.mark.parametrize(("args", "fragments"), [
    (["map", "synth", "WHERE/s.nc", "--width-km", "1e308"], ["width_km"]),
    (["comms", "table", "--sizes", "1-99999999999999999999999"], ["--sizes"]),
    (["comms", "table", "--sizes", "3", "--steps", "99999999999999999999999"], ["--steps"]),
])
def test_the_huge_sizes_that_once_crashed_or_hung(tmp_path, args, fragments):
    args = [a.replace("WHERE", str(tmp_path)) for a in args]
    assert_user_error(run(*args), *fragments)
