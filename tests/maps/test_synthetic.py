"""The synthetic default map: seeding, spectrum, continuation, cache, and the Kansas comparison."""

import math
from pathlib import Path

import numpy as np
import pytest

from coopnav.errors import CoopnavError
from coopnav.maps import (
    MagneticMap,
    _synthetic,
    default_map,
    fit_crustal_spectrum,
    radial_power_spectrum,
    synthetic_map,
    upward_continue,
)
from coopnav.maps._lattice import metres_per_degree

#: A small map for the cache and seeding checks: 20 km x 10 km at 200 m.
SMALL = {"width_km": 20.0, "height_km": 10.0, "spacing_m": 200.0}

#: Fits of the default map over 20 seeds gave beta 2.651 +- 0.031 and depth 1696 +- 2.4 m; of
#: the rough map (beta 1.8, depth 600 m) 1.824 +- 0.028 and 598 +- 2.2 m. The slope is biased
#: by about +0.05 because the lowest bins are wide next to their wavenumber and the spectrum is
#: convex there; the tolerances are that bias plus about 5 sigma, and 6 sigma on the depth.
BETA_RECOVERY_TOL = 0.2
DEPTH_RECOVERY_TOL_M = 15.0

#: Kansas comparison (brief): slope within 0.5, depth within 40 %, std within 25 %. The Kansas fit
#: itself is uncertain by about 0.35 in slope and 180 m in depth (1 sigma, from its residuals).
KANSAS_BETA_TOL = 0.5
KANSAS_DEPTH_RTOL = 0.4
KANSAS_STD_RTOL = 0.25


@pytest.fixture(scope="module")
def reference_map() -> MagneticMap:
    """The default map at 305 m, uncached."""
    return synthetic_map(cache=False)


@pytest.fixture(scope="module")
def kansas(kansas_dir: Path) -> tuple[np.ndarray, float, float]:
    """The Kansas grid (nT, rows north) and its metric spacings dx, dy in metres."""
    if not (kansas_dir / "map.csv").is_file():
        pytest.skip(f"Kansas grid not found at {kansas_dir}")
    values = np.loadtxt(kansas_dir / "map.csv", delimiter=",")
    lon = np.loadtxt(kansas_dir / "xx.csv", delimiter=",")
    lat = np.loadtxt(kansas_dir / "yy.csv", delimiter=",")
    east_m, north_m = metres_per_degree(float(lat.mean()))
    return values, float(np.diff(lon).mean() * east_m), float(np.diff(lat).mean() * north_m)


@pytest.fixture(autouse=True)
def cache_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh cache root under tmp_path for every test, so none writes the user's cache;
    returns its maps folder."""
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path))
    return tmp_path / "maps"


def assert_same_map(a: MagneticMap, b: MagneticMap) -> None:
    np.testing.assert_array_equal(a.anomaly_nt, b.anomaly_nt)
    np.testing.assert_array_equal(a.x_m, b.x_m)
    np.testing.assert_array_equal(a.y_m, b.y_m)
    assert (a.altitude_m, a.crs, a.source, a.attrs) == (b.altitude_m, b.crs, b.source, b.attrs)


# -- (a) seeding, (b) std, (h) extent -------------------------------------------------------


def test_same_seed_same_map_other_seed_other_map() -> None:
    first = synthetic_map(seed=3, cache=False, **SMALL)
    assert_same_map(first, synthetic_map(seed=3, cache=False, **SMALL))
    other = synthetic_map(seed=4, cache=False, **SMALL)
    assert np.corrcoef(first.anomaly_nt.ravel(), other.anomaly_nt.ravel())[0, 1] < 0.5


def test_std_is_exact_at_reference_altitude_only(reference_map: MagneticMap) -> None:
    assert reference_map.anomaly_nt.std() == pytest.approx(200.0, rel=1e-9)
    assert abs(reference_map.anomaly_nt.mean()) < 1e-9
    odd = synthetic_map(std_nt=57.0, reference_altitude_m=1000.0, altitude_m=1000.0,
                        cache=False, **SMALL)
    assert odd.anomaly_nt.std() == pytest.approx(57.0, rel=1e-9)
    higher = synthetic_map(altitude_m=1305.0, cache=False)
    assert higher.anomaly_nt.std() < reference_map.anomaly_nt.std()


def test_default_map_covers_the_flights(reference_map: MagneticMap, cache_folder: Path) -> None:
    m = default_map()
    x0, x1, y0, y1 = m.extent_m
    assert (x0, y0) == (0.0, 0.0)
    assert x1 >= 250e3 and y1 >= 60e3
    assert 100.0 <= m.dx_m <= 250.0 and m.dx_m == m.dy_m
    assert m.altitude_m == 305.0 and m.crs is None
    assert "seed=0" in m.source and m.attrs["beta"] == "2.6"
    assert_same_map(m, reference_map)


def test_metadata_records_every_parameter() -> None:
    m = synthetic_map(seed=7, beta=3.1, depth_m=900.0, cache=False, **SMALL)
    for name, value in (("seed", 7), ("beta", 3.1), ("depth_m", 900.0), ("std_nt", 200.0),
                        ("width_km", 20.0), ("reference_altitude_m", 305.0)):
        assert m.attrs[name] == repr(value)
        assert f"{name}={value:g}" in m.source


# -- (c) spectrum recovery, (d) Kansas --------------------------------------------------------


def test_fitted_spectrum_recovers_the_inputs(reference_map: MagneticMap) -> None:
    k, power = radial_power_spectrum(reference_map.anomaly_nt, 200.0, 200.0)
    beta, depth_m, _ = fit_crustal_spectrum(k, power)
    assert beta == pytest.approx(2.6, abs=BETA_RECOVERY_TOL)
    assert depth_m == pytest.approx(1700.0, abs=DEPTH_RECOVERY_TOL_M)
    rough = synthetic_map(seed=1, beta=1.8, depth_m=600.0, cache=False)
    k, power = radial_power_spectrum(rough.anomaly_nt, 200.0, 200.0)
    beta, depth_m, _ = fit_crustal_spectrum(k, power)
    assert beta == pytest.approx(1.8, abs=BETA_RECOVERY_TOL)
    assert depth_m == pytest.approx(600.0, abs=DEPTH_RECOVERY_TOL_M)


def test_defaults_are_the_kansas_fit(kansas: tuple[np.ndarray, float, float]) -> None:
    """The documented provenance: the Hann-tapered Kansas fit gives beta 2.49 and h 1695 m,
    which docs/method.md section 7 rounds to the defaults 2.6 and 1.7 km (fit error 0.35 and
    180 m)."""
    values, dx, dy = kansas
    beta, depth_m, _ = fit_crustal_spectrum(*radial_power_spectrum(values, dx, dy, taper="hann"))
    assert beta == pytest.approx(_synthetic.DEFAULT_BETA, abs=0.15)
    assert depth_m == pytest.approx(_synthetic.DEFAULT_DEPTH_M, rel=0.05)


def test_default_map_resembles_kansas(
    kansas: tuple[np.ndarray, float, float], reference_map: MagneticMap
) -> None:
    values, dx, dy = kansas
    k_kansas, p_kansas = radial_power_spectrum(values, dx, dy, taper="hann")
    beta_k, depth_k, _ = fit_crustal_spectrum(k_kansas, p_kansas)
    # The periodic synthetic needs no taper; it is fitted over the wavenumbers Kansas resolves.
    k, power = radial_power_spectrum(reference_map.anomaly_nt, 200.0, 200.0)
    beta_s, depth_s, _ = fit_crustal_spectrum(k, power, k_kansas.min(), k_kansas.max())
    assert beta_s == pytest.approx(beta_k, abs=KANSAS_BETA_TOL)
    assert depth_s == pytest.approx(depth_k, rel=KANSAS_DEPTH_RTOL)
    assert reference_map.anomaly_nt.std() == pytest.approx(values.std(), rel=KANSAS_STD_RTOL)


# -- (e) continuation -------------------------------------------------------------------------


def test_higher_map_is_the_reference_continued_upward(reference_map: MagneticMap) -> None:
    high = synthetic_map(altitude_m=3050.0, cache=False)
    continued = upward_continue(reference_map.anomaly_nt, 200.0, 200.0, 2745.0, pad="none")
    np.testing.assert_allclose(continued, high.anomaly_nt, rtol=0, atol=1e-9 * 200.0)
    via_map = reference_map.upward(to_m=3050.0, pad="none")
    np.testing.assert_allclose(via_map.anomaly_nt, high.anomaly_nt, rtol=0, atol=1e-9 * 200.0)


def test_lower_map_is_finite_and_continues_to_the_reference(reference_map: MagneticMap) -> None:
    ground = synthetic_map(altitude_m=0.0, cache=False)
    assert np.isfinite(ground.anomaly_nt).all()
    assert ground.anomaly_nt.std() > reference_map.anomaly_nt.std()
    continued = upward_continue(ground.anomaly_nt, 200.0, 200.0, 305.0, pad="none")
    np.testing.assert_allclose(continued, reference_map.anomaly_nt, rtol=0, atol=1e-9 * 200.0)
    at_sources = synthetic_map(altitude_m=0.0, reference_altitude_m=305.0, depth_m=305.0,
                               cache=False, **SMALL)
    assert np.isfinite(at_sources.anomaly_nt).all()


# -- (f) cache --------------------------------------------------------------------------------


def _refuse(*args: object) -> None:
    raise AssertionError("the map was generated again instead of read from the cache")


def test_second_call_reads_the_cache(cache_folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fresh = synthetic_map(cache=False, **SMALL)
    first = synthetic_map(**SMALL)
    assert_same_map(first, fresh)
    files = list(cache_folder.glob("*.nc"))
    assert len(files) == 1
    monkeypatch.setattr(_synthetic, "_synthetic_field", _refuse)
    assert_same_map(synthetic_map(**SMALL), fresh)
    with pytest.raises(AssertionError, match="generated again"):
        synthetic_map(seed=1, **SMALL)


def test_cache_key_covers_every_parameter() -> None:
    base = {"seed": 0, "width_km": 300.0, "height_km": 80.0, "spacing_m": 200.0,
            "std_nt": 200.0, "altitude_m": 305.0, "beta": 2.6, "depth_m": 1700.0,
            "reference_altitude_m": 305.0}
    paths = {_synthetic.cache_path(_synthetic._checked_params(**base))}
    for name, value in base.items():
        changed = {**base, name: value + 1}
        paths.add(_synthetic.cache_path(_synthetic._checked_params(**changed)))
    assert len(paths) == len(base) + 1


@pytest.mark.parametrize("damage", ["garbage", "truncated", "other key"])
def test_damaged_cache_file_is_regenerated(
    cache_folder: Path, monkeypatch: pytest.MonkeyPatch, damage: str
) -> None:
    fresh = synthetic_map(**SMALL)
    (path,) = cache_folder.glob("*.nc")
    if damage == "garbage":
        path.write_bytes(b"not a netCDF file")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        synthetic_map(seed=5, cache=False, **SMALL).to_netcdf(path)
    assert_same_map(synthetic_map(**SMALL), fresh)
    monkeypatch.setattr(_synthetic, "_synthetic_field", _refuse)
    assert_same_map(synthetic_map(**SMALL), fresh)


def test_unwritable_cache_warns_and_still_returns(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(blocker))
    with pytest.warns(RuntimeWarning, match="not cached"):
        m = synthetic_map(**SMALL)
    assert_same_map(m, synthetic_map(cache=False, **SMALL))


def test_cache_off_writes_nothing(cache_folder: Path) -> None:
    synthetic_map(cache=False, **SMALL)
    assert not cache_folder.exists()


def test_cache_file_reads_back_through_load_map(cache_folder: Path) -> None:
    try:
        from coopnav.maps import _formats  # noqa: F401
    except ImportError as err:
        pytest.skip(f"map file formats not available yet ({err})")
    from coopnav.maps import load_map

    fresh = synthetic_map(**SMALL)
    (path,) = cache_folder.glob("*.nc")
    loaded = load_map(path)
    np.testing.assert_array_equal(loaded.anomaly_nt, fresh.anomaly_nt)
    np.testing.assert_array_equal(loaded.x_m, fresh.x_m)
    assert loaded.altitude_m == fresh.altitude_m


# -- (g) bad parameters -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"width_km": 0.0}, "width_km"),
        ({"width_km": math.inf}, "width_km"),
        ({"width_km": 1.0}, "width_km"),
        ({"width_km": 1e5}, "width_km"),
        ({"height_km": -80.0}, "height_km"),
        ({"height_km": "tall"}, "height_km"),
        ({"spacing_m": 5.0}, "spacing_m"),
        ({"spacing_m": 6000.0}, "spacing_m"),
        ({"spacing_m": math.nan}, "spacing_m"),
        ({"std_nt": 0.0}, "std_nt"),
        ({"std_nt": None}, "std_nt"),
        ({"std_nt": 1e308}, "std_nt"),  # the scaling would overflow to an infinite map
        ({"altitude_m": -1.0}, "altitude_m"),
        ({"altitude_m": 0.0, "depth_m": 100.0}, "altitude_m"),
        ({"beta": 0.0}, "beta"),
        ({"beta": math.nan}, "beta"),
        ({"depth_m": -5.0}, "depth_m"),
        ({"reference_altitude_m": math.inf}, "reference_altitude_m"),
        ({"cache": "yes"}, "cache"),
    ],
)
def test_bad_parameters_name_themselves(changes: dict[str, object], name: str) -> None:
    with pytest.raises(CoopnavError, match=name) as info:
        synthetic_map(**changes)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)


# -- spectral tools ---------------------------------------------------------------------------


def test_fit_is_exact_on_model_spectrum() -> None:
    k = np.linspace(1e-4, 5e-3, 50)
    power = np.exp(4.0 - 2.3 * np.log(k) - 2 * k * 1200.0)
    beta, depth_m, log_amplitude = fit_crustal_spectrum(k, power)
    assert (beta, depth_m, log_amplitude) == pytest.approx((2.3, 1200.0, 4.0), rel=1e-9)
    beta, depth_m, _ = fit_crustal_spectrum(k, power, k_min=1e-3, k_max=3e-3)
    assert (beta, depth_m) == pytest.approx((2.3, 1200.0), rel=1e-9)
    with pytest.raises(CoopnavError, match="usable bins"):
        fit_crustal_spectrum(k, power, k_min=4.9e-3)


def test_radial_spectrum_finds_a_wave() -> None:
    dx, dy, n = 100.0, 150.0, 64
    k_wave = 2 * np.pi * 8 / (n * dx)
    values = np.tile(10.0 * np.cos(k_wave * np.arange(n) * dx), (n, 1)) + 3.0
    k, power = radial_power_spectrum(values, dx, dy)
    assert k[np.argmax(power)] == pytest.approx(k_wave, rel=0.05)


@pytest.mark.parametrize("taper", ["none", "hann", "tukey"])
def test_white_noise_density_is_its_variance_times_cell_area(taper: str) -> None:
    """The normalization: white noise of variance s^2 has density s^2 dx dy at every k, with
    the taper's power loss undone."""
    sigma, dx, dy = 3.0, 50.0, 80.0
    noise = np.random.default_rng(2).normal(0.0, sigma, (256, 256))
    _, power = radial_power_spectrum(noise, dx, dy, taper=taper)  # type: ignore[arg-type]
    assert power.mean() == pytest.approx(sigma**2 * dx * dy, rel=0.05)


def test_radial_spectrum_options_and_errors() -> None:
    iy, ix = np.indices((40, 50), dtype=float)
    plane = 3.0 * ix - 2.0 * iy
    _, power = radial_power_spectrum(plane, 100.0, 100.0, detrend="plane")
    assert power.max() < 1e-12
    for taper in ("hann", "tukey"):
        k, power = radial_power_spectrum(plane, 100.0, 100.0, n_bins=10, taper=taper)
        assert k.size <= 10 and np.all(power >= 0)
    holed = plane.copy()
    holed[3, 4] = np.nan
    for kwargs, match in (
        ({"values": holed}, "NaN"),
        ({"taper": "kaiser"}, "taper"),
        ({"detrend": "quadratic"}, "detrend"),
        ({"n_bins": 0}, "n_bins"),
        ({"dx_m": 0.0}, "dx_m"),
        ({"taper": "tukey", "tukey_alpha": 2.0}, "tukey_alpha"),
    ):
        args = {"values": plane, "dx_m": 100.0, "dy_m": 100.0, **kwargs}
        with pytest.raises(CoopnavError, match=match):
            radial_power_spectrum(**args)  # type: ignore[arg-type]
