"""A batch folder as one xarray Dataset over ``trial``: the table's values, and the trials'
time series stacked where the batch kept them."""

import numpy as np
import pyarrow.parquet as pq
import pytest
import xarray as xr

from coopnav.errors import CoopnavError
from coopnav.montecarlo import Backend, load_dataset, run_batch


@pytest.fixture(scope="module")
def batch(tmp_path_factory, cooperative):
    folder = tmp_path_factory.mktemp("batch")
    result = run_batch(cooperative, 3, folder, seed=4, backend=Backend(workers=1),
                       timeseries=True)
    assert result.failed == 0
    return folder


def test_the_datasets_values_are_the_tables(batch):
    table = pq.read_table(batch / "trials.parquet").to_pandas()
    dataset = load_dataset(batch, timeseries=False)
    assert dataset["trial"].values.tolist() == table["trial"].tolist()
    numeric = [name for name in table.columns
               if name != "trial" and table[name].dtype.kind in "if"]
    assert "mean_position_error_m" in numeric and "lag_steps" in numeric
    for name in numeric:
        np.testing.assert_array_equal(dataset[name].values, table[name].to_numpy(), name)
        assert dataset[name].dims == ("trial",)
        assert dataset[name].attrs["units"] and dataset[name].attrs["long_name"]
    assert dataset["mean_position_error_m"].attrs["units"] == "m"
    assert dataset["config_sha256"].values.tolist() == table["config_sha256"].tolist()
    assert "seed_spawn_key" not in dataset  # a list per trial, not a scalar
    assert set(dataset.dims) == {"trial"}


def test_time_series_are_stacked_along_trial(batch):
    dataset = load_dataset(batch)
    assert dataset.sizes["trial"] == 3
    for trial in range(3):
        with xr.open_dataset(batch / "timeseries" / f"trial-{trial:06d}.nc") as part:
            for name in ("truth_x_m", "pf_sigma_x_m", "pf_nees"):
                np.testing.assert_array_equal(dataset[name].sel(trial=trial).values,
                                              part[name].values)
            # The table's worst lag keeps its name; the series' lag per step takes a suffix.
            np.testing.assert_array_equal(dataset["lag_steps_series"].sel(trial=trial),
                                          part["lag_steps"].values)
    assert dataset["truth_x_m"].dims == ("trial", "time", "uav")
    table = pq.read_table(batch / "trials.parquet").to_pandas()
    np.testing.assert_array_equal(dataset["lag_steps"].values, table["lag_steps"].to_numpy())
    assert dataset["pf_nees"].attrs["long_name"]


def test_a_batch_without_time_series_gives_the_table_only(tmp_path, dead_reckoning):
    run_batch(dead_reckoning, 2, tmp_path, seed=1, backend=Backend(workers=1))
    dataset = load_dataset(tmp_path)
    assert set(dataset.dims) == {"trial"} and dataset.sizes["trial"] == 2


def test_a_folder_without_a_table_is_a_user_error(tmp_path):
    with pytest.raises(CoopnavError, match=r"trials\.parquet"):
        load_dataset(tmp_path)
