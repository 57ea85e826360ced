"""What a run writes of the estimated magnetic offsets: the netCDF variables, the summary's
final offsets, the offsets figure, and the Monte Carlo row; and that a run without estimated
offsets writes none of them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from coopnav.config import resolve_config
from coopnav.metrics import final_offsets, summarize
from coopnav.montecarlo import _trial, trial_seeds
from coopnav.montecarlo._trial import TrialTask, batch_config, config_sha256, run_trial_row
from coopnav.plots import OFFSET_PANELS, OFFSET_WORST, offset_panel_uavs, plot_offsets
from coopnav.results import OFFSET_LONG_NAMES, write_run
from coopnav.simulation import TrialRecord, run_trial

BIAS_NT = 30.0
BIASED_UAV = 1
OFFSET_VARIABLES = ("offset_nt", "offset_sigma_nt", "map_offset_nt", "map_offset_sigma_nt",
                    "true_offset_nt")
SUMMARY_LISTS = ("offset_final_nt", "offset_final_sigma_nt", "true_offset_final_nt")
SUMMARY_SCALARS = ("offset_final_error_nt", "offset_final_error_tracked_nt")


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def config_of(*overrides: str):
    return resolve_config(overrides=[
        "scenario.n_uavs=3", "scenario.duration_s=60", "filter.particles=200",
        "output.particle_snapshots=0",
        f"faults.mag_bias={{bias_nt={BIAS_NT}, uavs=[{BIASED_UAV}]}}", *overrides])


@pytest.fixture(scope="module")
def estimated(nav_map, tmp_path_factory) -> tuple[TrialRecord, list[Path], Path]:
    """A trial estimating the offsets, its files written: (record, paths written, folder)."""
    record = run_trial(config_of("filter.offsets=estimated"), 4, nav_map)
    out = tmp_path_factory.mktemp("estimated")
    return record, write_run(record, summarize(record), nav_map, out), out


@pytest.fixture(scope="module")
def not_estimated(nav_map, tmp_path_factory) -> tuple[TrialRecord, list[Path], Path]:
    """The same trial without offset states."""
    record = run_trial(config_of(), 4, nav_map)
    out = tmp_path_factory.mktemp("not-estimated")
    return record, write_run(record, summarize(record), nav_map, out), out


def test_the_timeseries_holds_the_offsets_with_units_on_the_radio_steps(estimated) -> None:
    record, _, out = estimated
    shape = (record.radio_step_k.size, 3)
    with xr.open_dataset(out / "timeseries.nc") as ds:
        np.testing.assert_allclose(ds["radio_time"], record.radio_step_k * record.dt_s)
        for name in OFFSET_VARIABLES:
            variable = ds[name]
            assert variable.dims == ("radio_time", "uav")
            assert variable.shape == shape
            assert variable.attrs["units"] == "nT"
            assert variable.attrs["long_name"] == OFFSET_LONG_NAMES[name]
            np.testing.assert_allclose(variable.values, getattr(record, name), rtol=1e-6,
                                       atol=1e-6)
        assert np.isfinite(ds["offset_nt"]).all()
        # No map error (map.error_std_nt = 0): no map states.
        assert np.isnan(ds["map_offset_nt"]).all()
        truth = ds["true_offset_nt"].values
    expected = np.zeros(3)
    expected[BIASED_UAV] = BIAS_NT
    np.testing.assert_array_equal(truth, np.broadcast_to(expected, shape))


def test_the_summary_gives_the_last_radio_step_of_the_offsets(estimated) -> None:
    record, _, out = estimated
    summary = json.loads((out / "summary.json").read_text())
    assert summary["offset_final_nt"] == pytest.approx(record.offset_nt[-1].tolist())
    assert summary["offset_final_sigma_nt"] == pytest.approx(record.offset_sigma_nt[-1].tolist())
    assert summary["true_offset_final_nt"] == [0.0, BIAS_NT, 0.0]
    error = np.abs(record.offset_nt[-1] - record.true_offset_nt[-1])
    assert summary["offset_final_error_nt"] == pytest.approx(error.max())
    tracked = record.config.scenario.tracked_uav
    assert summary["offset_final_error_tracked_nt"] == pytest.approx(error[tracked])
    # The filter found the biased magnetometer: its estimate is the bias, within its sigma.
    assert abs(summary["offset_final_nt"][BIASED_UAV] - BIAS_NT) < 4 * max(
        summary["offset_final_sigma_nt"][BIASED_UAV], 0.5)


def test_the_final_error_is_the_largest_over_the_uavs_in_the_group(estimated) -> None:
    record, _, _ = estimated
    estimate = record.offset_nt.copy()
    estimate[-1] = record.true_offset_nt[-1] + np.array([1.0, -4.0, 2.0])
    designed = dataclasses.replace(record, offset_nt=estimate)
    tracked = record.config.scenario.tracked_uav
    final = final_offsets(designed)
    assert final["offset_final_error_nt"] == pytest.approx(4.0)
    assert final["offset_final_error_tracked_nt"] == pytest.approx([1.0, 4.0, 2.0][tracked])
    lost = np.array([np.inf, 10.0, np.inf])  # UAV 1 lost before the last step: left out
    assert final_offsets(dataclasses.replace(designed, lost_at_s=lost))[
        "offset_final_error_nt"] == pytest.approx(2.0)
    estimate[-1, 2] = np.nan
    blind = final_offsets(dataclasses.replace(designed, offset_nt=estimate, lost_at_s=lost))
    assert blind["offset_final_nt"][2] is None
    assert blind["offset_final_error_nt"] == pytest.approx(1.0)
    json.dumps(blind, allow_nan=False)


def test_the_offsets_figure_is_written(estimated) -> None:
    _, written, out = estimated
    path = out / "offsets.png"
    assert path in written
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_estimated_offsets_none_of_them_is_written(not_estimated) -> None:
    record, written, out = not_estimated
    assert record.offset_nt is None and record.true_offset_nt is None
    with xr.open_dataset(out / "timeseries.nc") as ds:
        assert "ess" in ds  # the filter's own outputs are there
        assert not set(OFFSET_VARIABLES) & set(ds.data_vars)
    summary = json.loads((out / "summary.json").read_text())
    assert "mean_position_error_m" in summary
    assert not {*SUMMARY_LISTS, *SUMMARY_SCALARS} & set(summary)
    assert out / "tracks.png" in written
    assert not (out / "offsets.png").exists()


def test_the_monte_carlo_row_carries_the_scalars_not_the_lists(nav_map, monkeypatch) -> None:
    monkeypatch.setattr(_trial, "_navigation_map", lambda _: nav_map)
    config = batch_config(config_of("filter.offsets=estimated"))
    row = run_trial_row(TrialTask(config, config_sha256(config), 0, trial_seeds(0, 1)[0]))
    assert row["error"] is None
    for key in SUMMARY_SCALARS:
        assert isinstance(row[key], float)
    assert not set(SUMMARY_LISTS) & set(row)


def test_a_large_group_shows_the_tracked_uav_and_the_worst() -> None:
    assert offset_panel_uavs(np.arange(OFFSET_PANELS, dtype=float), 3) == list(
        range(OFFSET_PANELS))
    n = OFFSET_PANELS + 4
    final_error = np.arange(n, dtype=float)
    final_error[n - 2] = np.nan  # counts as the least error
    uavs = offset_panel_uavs(final_error, 5)
    assert uavs == [5, n - 1, *range(n - 3, n - 2 - OFFSET_WORST, -1)]
    rows = 10
    time_s = np.arange(1, rows + 1) * 0.2
    truth = np.zeros((rows, n))
    estimate = np.broadcast_to(final_error, (rows, n)).copy()
    figure = plot_offsets(time_s, estimate, np.ones((rows, n)), truth, 5, "offsets")
    shown = [ax for ax in figure.axes if ax.get_visible()]
    assert [ax.get_title() for ax in shown] == [
        "UAV 5 (tracked)", *(f"UAV {uav}" for uav in uavs[1:])]
    assert all(ax.get_ylabel() == "offset (nT)" for ax in shown[::4])
    assert shown[-1].get_xlabel() == "time since GNSS loss (s)"
    labels = [text.get_text() for text in shown[0].get_legend().get_texts()]
    assert labels == ["estimate +/- 2 sigma", "estimate", "truth"]
    assert f"of {n} UAVs" in figure.get_suptitle()
    plt.close(figure)
