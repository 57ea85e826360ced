"""Gridding scattered survey points with equivalent sources: real BGS data and a known truth."""

from __future__ import annotations

import json
import resource
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from pyproj import Geod, Transformer

from coopnav.errors import CoopnavError
from coopnav.maps import GriddingResult, grid_survey, metric_crs, read_survey
from coopnav.maps._survey import BGS_CREDIT, BGS_LICENSE

#: About 1 x 0.3 degrees of the north Scotland coast (885 survey points at 305 m).
SUB_REGION = (-4.5, -3.5, 58.75, 59.05)
#: Two candidates keep the default test run fast; the full defaults are exercised by the slow test.
SUB_DEPTHS_M = (1000.0, 2000.0)
SUB_DAMPINGS = (0.1,)
#: Over random_state 0..9 these settings scored blocked hold-out R^2 0.825..0.948 on the
#: sub-region (177 test points in few 2 km blocks, so the score varies); 0.8 is below all.
SUB_MIN_R2 = 0.8

#: The north Scotland strip of docs/method.md section 7 and the requirement on gridding it.
STRIP = (-6.3, -2.8, 58.55, 59.15)
STRIP_MAX_SECONDS = 120.0
STRIP_MAX_BYTES = 4e9
STRIP_MIN_R2 = 0.9

#: Synthetic survey: a small box in the Po valley, away from the BGS data.
SYNTH_REGION = (10.0, 10.4, 45.0, 45.2)


@pytest.fixture(scope="module")
def bgs_path(shared_maps: Path) -> Path:
    return shared_maps / "britain-magnetic.csv.xz"


@pytest.fixture(scope="module")
def bgs_survey(bgs_path: Path) -> pd.DataFrame:
    return read_survey(bgs_path)


@pytest.fixture(scope="module")
def sub_result(bgs_survey: pd.DataFrame) -> GriddingResult:
    return grid_survey(bgs_survey, SUB_REGION, depths_m=SUB_DEPTHS_M, dampings=SUB_DAMPINGS)


# -- a synthetic survey with a known field ------------------------------------------------


class PointSourceField:
    """A harmonic field: point sources 2.5-4 km below a transverse Mercator frame."""

    def __init__(self, seed: int = 42, n_sources: int = 10) -> None:
        rng = np.random.default_rng(seed)
        self.x = rng.uniform(-20e3, 20e3, n_sources)
        self.y = rng.uniform(-14e3, 14e3, n_sources)
        self.z = -rng.uniform(2500.0, 4000.0, n_sources)
        # scaled to a realistic anomaly: about 34 nT standard deviation at 300 m
        self.strength = 3e5 * rng.normal(0.0, 1.0, n_sources)

    def __call__(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        r = np.sqrt((x[..., None] - self.x) ** 2 + (y[..., None] - self.y) ** 2
                    + (z[..., None] - self.z) ** 2)
        return (self.strength / r).sum(axis=-1)


@pytest.fixture(scope="module")
def synthetic() -> tuple[pd.DataFrame, PointSourceField]:
    """East-west lines 2 km apart, a point every 400 m, flown at 300 +- 20 m."""
    rng = np.random.default_rng(7)
    field = PointSourceField()
    lon0 = 0.5 * (SYNTH_REGION[0] + SYNTH_REGION[1])
    lat0 = 0.5 * (SYNTH_REGION[2] + SYNTH_REGION[3])
    crs = metric_crs(lon0, lat0, "tmerc")
    x, y = np.meshgrid(np.arange(-17e3, 17e3, 400.0), np.arange(-12e3, 12e3, 2000.0))
    x = (x + rng.normal(0.0, 30.0, x.shape)).ravel()
    y = (y + rng.normal(0.0, 30.0, y.shape)).ravel()
    z = 300.0 + rng.normal(0.0, 20.0, x.shape)
    lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
    survey = pd.DataFrame({"longitude": lon, "latitude": lat, "height_m": z,
                           "anomaly_nt": field(x, y, z)})
    return survey, field


@pytest.mark.parametrize("altitude_m", [305.0, 800.0])
def test_synthetic_field_recovered_at_altitude(synthetic, altitude_m):
    survey, field = synthetic
    result = grid_survey(survey, SYNTH_REGION, altitude_m=altitude_m, depths_m=(1500.0,),
                         dampings=(0.01,))
    grid = result.map
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    truth = field(x, y, np.full_like(x, altitude_m))
    error = grid.anomaly_nt - truth
    # measured: 3-3.7 % of the field's spread overall (the edges, beyond the outermost line,
    # dominate) and 0.5 % well inside the flown area; hold-out R^2 0.986
    assert np.sqrt(np.mean(error**2)) < 0.05 * truth.std()
    inside = (np.abs(x) < 12e3) & (np.abs(y) < 7e3)
    assert np.sqrt(np.mean(error[inside] ** 2)) < 0.01 * truth.std()
    assert result.holdout_r2 > 0.97
    assert grid.altitude_m == altitude_m
    assert "credit" not in grid.attrs


def test_max_distance_masks_nodes_far_from_the_survey(synthetic):
    survey, _ = synthetic
    west_half = survey[survey["longitude"] < 10.2]
    grid = grid_survey(west_half, SYNTH_REGION, depths_m=(1500.0,), dampings=(0.01,),
                       max_distance_m=2000.0).map
    x, _ = np.meshgrid(grid.x_m, grid.y_m)
    assert np.isnan(grid.anomaly_nt[x > 2500.0]).all()
    # lines are 2 km apart, so every node over the flown half is within 2 km of a point
    assert np.isfinite(grid.anomaly_nt[x < -1000.0]).all()


# -- the real BGS survey ------------------------------------------------------------------


def test_read_survey_bgs_file(bgs_survey):
    assert list(bgs_survey.columns) == ["longitude", "latitude", "height_m", "anomaly_nt"]
    assert len(bgs_survey) == 541_508
    assert all(dtype == np.float64 for dtype in bgs_survey.dtypes)
    assert bgs_survey.attrs["credit"] == BGS_CREDIT
    assert bgs_survey.attrs["license"] == BGS_LICENSE


def test_sub_region_holdout_score(sub_result):
    assert sub_result.holdout_r2 > SUB_MIN_R2
    assert 0 < sub_result.holdout_rmse_nt < 20.0
    assert sub_result.n_train + sub_result.n_test == sub_result.n_points == 885
    assert (sub_result.depth_m, sub_result.damping) in {
        (depth, damping) for depth, damping, _ in sub_result.candidate_r2}
    assert len(sub_result.candidate_r2) == len(SUB_DEPTHS_M) * len(SUB_DAMPINGS)
    assert sub_result.seconds > 0


def test_report_summarises_the_result(sub_result):
    report = sub_result.report()
    assert report["holdout_r2"] == sub_result.holdout_r2
    assert report["n_points"] == 885
    assert (report["nx"], report["ny"]) == (sub_result.map.nx, sub_result.map.ny)
    assert report["credit"] == BGS_CREDIT
    assert json.loads(json.dumps(report)) == report


def test_sub_region_map_geometry(sub_result):
    grid = sub_result.map
    assert grid.dx_m == pytest.approx(500.0) and grid.dy_m == pytest.approx(500.0)
    assert grid.altitude_m == 305.0
    assert grid.nan_fraction == 0
    west, east, south, north = SUB_REGION
    assert grid.lon is not None and grid.lat is not None
    assert np.all((grid.lon >= west) & (grid.lon <= east))
    assert np.all((grid.lat >= south) & (grid.lat <= north))
    # the inner rectangle: as wide as the northern (shorter) edge, as tall as the meridian
    geod = Geod(ellps="WGS84")
    north_edge_m = geod.line_length([west, east], [north, north])
    meridian_m = geod.line_length([west, west], [south, north])
    width, height = grid.x_m[-1] - grid.x_m[0], grid.y_m[-1] - grid.y_m[0]
    assert north_edge_m - 1500.0 < width <= north_edge_m + 10.0
    assert meridian_m - 1500.0 < height <= meridian_m
    assert grid.extent_m[0] == pytest.approx(-grid.extent_m[1])


def test_sub_region_map_reproduces_survey_points(sub_result, bgs_survey):
    grid = sub_result.map
    west, east, south, north = SUB_REGION
    points = bgs_survey[bgs_survey["longitude"].between(west, east)
                        & bgs_survey["latitude"].between(south, north)]
    assert grid.crs is not None
    x, y = Transformer.from_crs("EPSG:4326", grid.crs, always_xy=True).transform(
        points["longitude"].to_numpy(), points["latitude"].to_numpy())
    predicted = grid.interpolate(x, y)
    inside = np.isfinite(predicted)
    assert inside.mean() > 0.95
    observed = points["anomaly_nt"].to_numpy()[inside]
    residual = observed - predicted[inside]
    # all points here were flown at the grid's 305 m, so the grid should pass near them:
    # measured R^2 0.99 and 2.9 nT RMS against a 29 nT spread
    assert 1 - np.sum(residual**2) / np.sum((observed - observed.mean()) ** 2) > 0.97
    assert np.sqrt(np.mean(residual**2)) < 0.2 * observed.std()


def test_sub_region_map_attributes_and_file(sub_result, tmp_path):
    grid = sub_result.map
    assert grid.attrs["credit"] == BGS_CREDIT
    assert grid.attrs["license"] == BGS_LICENSE
    assert "equivalent sources" in grid.attrs["method"]
    assert float(grid.attrs["holdout_r2"]) == pytest.approx(sub_result.holdout_r2, abs=1e-4)
    assert grid.attrs["n_points"] == "885"
    assert float(grid.attrs["eqs_depth_m"]) == sub_result.depth_m
    written = grid.to_netcdf(tmp_path / "sub.nc")
    with xr.open_dataset(written) as ds:
        assert ds["anomaly"].attrs["credit"] == BGS_CREDIT
        assert ds["anomaly"].shape == (grid.ny, grid.nx)


def test_credit_given_explicitly(synthetic):
    survey, _ = synthetic
    grid = grid_survey(survey, SYNTH_REGION, spacing_m=2000.0, depths_m=(1500.0,),
                       dampings=(0.1,), credit="Example survey", license="CC0").map
    assert grid.attrs["credit"] == "Example survey"
    assert grid.attrs["license"] == "CC0"


# -- reading survey files -----------------------------------------------------------------


def test_read_survey_flexible_names_and_compression(tmp_path):
    path = tmp_path / "survey.csv.gz"
    pd.DataFrame({"Lon": [1.0, 2.0], "LAT": [3.0, 4.0], "alt": [300, 310],
                  "TMI": [5.5, -6.0]}).to_csv(path, index=False)
    survey = read_survey(path)
    assert survey["anomaly_nt"].tolist() == [5.5, -6.0]
    assert survey["height_m"].tolist() == [300.0, 310.0]
    assert survey.attrs["source"] == str(path)
    assert "credit" not in survey.attrs


def test_read_survey_explicit_columns(tmp_path):
    path = tmp_path / "survey.csv"
    pd.DataFrame({"e": [1.0], "n": [2.0], "h": [3.0], "f": [4.0]}).to_csv(path, index=False)
    survey = read_survey(path, longitude="e", latitude="n", height="h", anomaly="f")
    assert survey.iloc[0].tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(CoopnavError, match="no column 'q'"):
        read_survey(path, longitude="e", latitude="n", height="h", anomaly="q")


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("lon,lat,height\n1,2,3\n", "no anomaly_nt column"),
        ("lon,lat,height,anomaly\n", "no data rows"),
        ("lon,lat,height,anomaly\n1,2,3,4\n1,2,3,abc\n", "column 'anomaly'.*row 2.*abc"),
        ("lon,lat,height,anomaly\n1,2,,4\n", "column 'height'.*row 1"),
        ("", "cannot read as CSV"),
    ],
)
def test_read_survey_bad_files(tmp_path, content, match):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(CoopnavError, match=match) as error:
        read_survey(path)
    assert str(path) in str(error.value)
    assert "\n" not in str(error.value)


def test_read_survey_missing_file(tmp_path):
    with pytest.raises(CoopnavError, match="not found"):
        read_survey(tmp_path / "nope.csv")


# -- bad gridding input -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"region": (10.4, 10.0, 45.0, 45.2)}, "must be ordered"),
        ({"region": (10.0, 10.4, 45.2, 45.0)}, "must be ordered"),
        ({"region": (10.0, np.nan, 45.0, 45.2)}, "finite"),
        ({"region": (20.0, 20.5, 45.0, 45.2)}, "no survey points in region"),
        ({"spacing_m": 0.0}, "spacing_m must be a positive"),
        ({"spacing_m": np.nan}, "spacing_m must be a positive"),
        ({"altitude_m": -1.0}, "altitude_m must be"),
        ({"altitude_m": np.inf}, "altitude_m must be"),
        ({"test_size": 1.0}, "test_size"),
        ({"depths_m": ()}, "depths_m"),
        ({"dampings": (-1.0,)}, "dampings"),
        ({"max_distance_m": -5.0}, "max_distance_m"),
        ({"holdout_spacing_m": 1e6}, "holdout_spacing_m"),
        ({"projection": "mercator"}, "projection"),
    ],
)
def test_grid_survey_bad_input(synthetic, changes, match):
    survey, _ = synthetic
    arguments = {"region": SYNTH_REGION, **changes}
    with pytest.raises(CoopnavError, match=match) as error:
        grid_survey(survey, **arguments)
    assert "\n" not in str(error.value)


def test_grid_survey_needs_the_standard_columns(synthetic):
    survey, _ = synthetic
    with pytest.raises(CoopnavError, match=r"lacks column.*anomaly_nt"):
        grid_survey(survey.drop(columns="anomaly_nt"), SYNTH_REGION)


# -- the requirement: the north Scotland strip --------------------------------------------


@pytest.mark.slow
def test_north_scotland_strip(bgs_path):
    start = time.perf_counter()
    result = grid_survey(read_survey(bgs_path), STRIP, spacing_m=500.0, altitude_m=305.0)
    seconds = time.perf_counter() - start
    peak_bytes = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    grid = result.map
    assert seconds < STRIP_MAX_SECONDS
    assert peak_bytes < STRIP_MAX_BYTES
    assert result.holdout_r2 >= STRIP_MIN_R2
    assert result.n_points == 8874
    assert grid.x_m[-1] - grid.x_m[0] == pytest.approx(200e3, abs=2e3)
    # 66.7 km of meridian less ~1.3 km where the parallels curve in the projection
    assert grid.y_m[-1] - grid.y_m[0] == pytest.approx(66e3, abs=1.5e3)
    assert grid.attrs["credit"] == BGS_CREDIT
