"""A real grid flown straight from its file: a GXF (no altitude in the format) made of the
Kansas survey with 43 % of it NaN outside the surveyed area, as USGS grids come, flown with
``map.grid_altitude_m`` and with its holes as they are or filled (``map.fill``)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from coopnav.config import resolve_config
from coopnav.errors import CoopnavError
from coopnav.metrics import summarize
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map, map_notes

#: GXF's dummy value, read as NaN.
DUMMY = -1e32
#: Share of the grid outside the survey: the USGS grid behind the issue is 43 % NaN.
HOLES = 0.43
#: A short cooperative flight: 60 s, 2 UAVs, 300 particles.
FLIGHT = ["scenario.n_uavs=2", "scenario.duration_s=60", "filter.particles=300",
          "output.plots=false", "output.timeseries=false", "output.bound=false"]

pytestmark = pytest.mark.usefixtures("one_numba_thread")


@pytest.fixture(scope="module")
def survey_gxf(kansas_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Kansas grid as a geographic GXF with no altitude, NaN outside a survey whose
    boundary the lanes cross: a strip along the west edge and the north-east."""
    with h5py.File(kansas_dir / "map.h5", "r") as f:
        values = np.array(f["map"]).T
        lon, lat = np.array(f["xx"]).ravel(), np.array(f["yy"]).ravel()
    ny, nx = values.shape
    col, row = np.meshgrid(np.arange(nx) / nx, np.arange(ny) / ny)
    outside = (col < 0.08) | (col + 0.6 * row > 0.94)
    assert abs(outside.mean() - HOLES) < 0.02, outside.mean()
    values = np.where(outside, np.nan, values)
    head = ["#POINTS", str(nx), "#ROWS", str(ny), "#PTSEPARATION", str(lon[1] - lon[0]),
            "#RWSEPARATION", str(lat[1] - lat[0]), "#XORIGIN", str(lon[0]), "#YORIGIN",
            str(lat[0]), "#SENSE", "1", "#DUMMY", repr(DUMMY), "#MAP_PROJECTION", '"WGS 84"',
            '"WGS 84",6378137,0.0818191908426,0', "#GRID"]
    rows = [" ".join(repr(DUMMY) if np.isnan(v) else repr(float(v)) for v in line)
            for line in values]
    path = tmp_path_factory.mktemp("survey") / "kansas-survey.gxf"
    path.write_text("\n".join(head + rows) + "\n")
    return path


def test_a_grid_without_altitude_names_the_key(survey_gxf):
    config = resolve_config(None, None, [f"map.path='{survey_gxf}'"])
    with pytest.raises(CoopnavError, match=r"set map\.grid_altitude_m") as err:
        load_navigation_map(config.map)
    assert "--altitude-m" not in str(err.value)


@pytest.mark.parametrize("fill", [False, True])
def test_a_survey_grid_with_holes_flies_to_finite_errors(survey_gxf, fill):
    config = resolve_config(None, None, [
        *FLIGHT, f"map.path='{survey_gxf}'", "map.grid_altitude_m=305",
        f"map.fill={str(fill).lower()}"])
    navigation_map = load_navigation_map(config.map)
    assert (navigation_map.nan_fraction > 0.4) != fill
    record = run_trial(config, 0, navigation_map)
    summary = summarize(record)
    for key in ("mean_position_error_m", "mean_position_error_all_m",
                "dr_mean_position_error_m"):
        assert np.isfinite(summary[key]), (key, summary[key])
    assert np.isfinite(record.estimate).all()
    read = np.isfinite(record.magnetic_nt)
    if fill:
        assert read.all() and summary["readings_missing_s"] == 0
    else:
        # The lanes start in the hole along the west edge: no readings there, then readings.
        assert 0 < read.mean() < 1
        # One reading a radio step (both at 5 Hz): the tracked UAV's missing ones, in s.
        assert summary["readings_missing_s"] == pytest.approx((~read[:, 0]).sum() / 5.0)
        assert 0 < summary["readings_missing_s"] < 60
    (note,) = map_notes(config, navigation_map)
    assert "kansas-survey.gxf" in note and "305 m from map.grid_altitude_m" in note
    assert ("filled (map.fill)" in note) == fill and "% holes (NaN)" in note


def test_climbing_over_holes_needs_them_filled(survey_gxf):
    config = resolve_config(None, None, [
        f"map.path='{survey_gxf}'", "map.grid_altitude_m=305", "map.altitude_m=400"])
    with pytest.raises(CoopnavError, match=r"set map\.fill = true"):
        load_navigation_map(config.map)
    filled = load_navigation_map(config.map.model_copy(update={"fill": True}))
    assert filled.altitude_m == 400 and filled.nan_fraction == 0


def test_a_file_altitude_and_another_grid_altitude_are_refused(kansas_dir):
    config = resolve_config(None, None, [f"map.path='{kansas_dir / 'map.h5'}'",
                                         "map.grid_altitude_m=300"])
    with pytest.raises(CoopnavError, match=r"remove map\.grid_altitude_m"):
        load_navigation_map(config.map)
    assert map_notes(resolve_config(), load_navigation_map(resolve_config().map)) == []


def test_a_truth_file_without_altitude_takes_the_grid_altitude(survey_gxf):
    from coopnav.world import build_world

    truth = [f"map.path='{survey_gxf}'", "map.truth.kind='file'",
             f"map.truth.path='{survey_gxf}'"]
    config = resolve_config(None, None, [*FLIGHT, *truth, "map.grid_altitude_m=305"])
    navigation_map = load_navigation_map(config.map)
    world = build_world(config, navigation_map, np.random.default_rng(0))
    assert world.truth.altitude_m == 305 and world.truth.nan_fraction > 0.4
    bare = config.model_copy(update={"map": config.map.model_copy(
        update={"grid_altitude_m": None})})
    with pytest.raises(CoopnavError, match=r"map\.truth\.path .*set map\.grid_altitude_m"):
        build_world(bare, navigation_map, np.random.default_rng(0))


def test_run_says_what_map_it_flies_first_and_how_long_without_readings(survey_gxf, tmp_path):
    from cli_helpers import run

    overrides = [arg for setting in [*FLIGHT, f"map.path='{survey_gxf}'",
                                     "map.grid_altitude_m=305"] for arg in ("--set", setting)]
    result = run("run", "--out", tmp_path / "run", *overrides)
    assert result.exit_code == 0, result.output
    lines = result.stderr.splitlines()
    (first,) = [i for i, line in enumerate(lines) if line.startswith("map kansas-survey.gxf")]
    (last,) = [i for i, line in enumerate(lines) if "without a magnetometer reading" in line]
    # The note before the flight's progress lines end, the hole time after them.
    assert first < last and any("flying" in line for line in lines[first + 1:last])
    assert "holes (NaN) flown as they are" in lines[first]
