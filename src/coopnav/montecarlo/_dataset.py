"""A batch folder as one xarray Dataset over a ``trial`` dimension: the table's scalar
metrics and, where the batch kept them, the trials' time series stacked alongside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import xarray as xr

from coopnav.errors import CoopnavError
from coopnav.montecarlo._store import TrialStore

#: Units of a table column by the ending of its name (the rest are counts or ratios: "1").
UNITS_BY_SUFFIX = {"_m": "m", "_s": "s", "_deg": "degree", "_nt": "nT"}
#: Added to a time series variable whose name a table column already takes
#: (``lag_steps``: the table's worst lag, the series' lag per step and UAV).
SERIES_SUFFIX = "_series"


def load_dataset(folder: Path | str, timeseries: bool = True) -> xr.Dataset:
    """Read the batch in ``folder`` (``coopnav mc --out``) as one Dataset over ``trial``.

    Parameters
    ----------
    folder
        A batch folder holding ``trials.parquet``.
    timeseries
        Stack the trials' time series (``timeseries/trial-NNNNNN.nc``, ``coopnav mc
        --timeseries``) too, if the batch kept them; all are read into memory (an hour of
        eight UAVs is some 50 MB a trial), so ``False`` reads the table only.

    Returns
    -------
    xarray.Dataset
        One variable ``(trial,)`` per scalar column of the table (``seed_spawn_key``, a
        list, is left out; text columns are strings, "" for none), with ``units`` and
        ``long_name``; with time series, their variables with a leading ``trial``
        dimension (NaN for trials without a file; a name the table takes gets
        :data:`SERIES_SUFFIX`).

    Raises
    ------
    CoopnavError
        ``folder`` holds no ``trials.parquet``.
    """
    store = TrialStore(Path(folder))
    if not store.table_path.is_file():
        raise CoopnavError(f"{store.folder}: no trials.parquet; is it a coopnav mc --out "
                           "folder?")
    table = pq.read_table(store.table_path)
    trials = np.asarray(table.column("trial").to_numpy(), dtype=np.int64)
    data = {}
    for name, column in zip(table.column_names, table.columns, strict=True):
        if name == "trial" or not _is_scalar_type(column.type):
            continue
        data[name] = xr.Variable(("trial",), _column_values(column),
                                 {"units": _units(name), "long_name": f"{name} of the trial"})
    dataset = xr.Dataset(data, coords={"trial": ("trial", trials,
                                                 {"units": "1", "long_name": "trial index"})})
    dataset.attrs["source"] = str(store.table_path)
    if timeseries and store.timeseries.is_dir():
        series = _stacked_timeseries(store)
        if series is not None:
            series = series.rename({name: f"{name}{SERIES_SUFFIX}" for name in series.data_vars
                                    if name in dataset.data_vars})
            dataset = xr.merge([dataset, series], join="left", combine_attrs="drop_conflicts")
    return dataset


def _stacked_timeseries(store: TrialStore) -> xr.Dataset | None:
    paths = sorted(store.timeseries.glob("trial-*.nc"))
    if not paths:
        return None
    parts = []
    for path in paths:
        with xr.open_dataset(path) as part:
            parts.append(part.load())
    trials = [int(path.stem.removeprefix("trial-")) for path in paths]
    stacked = xr.concat(parts, dim="trial", data_vars="all", coords="minimal",
                        compat="override", join="outer", combine_attrs="drop_conflicts")
    # Each file's seed is -1 for a trial's own seed sequence: the table has the seeds.
    stacked.attrs.pop("seed", None)
    return stacked.assign_coords(trial=("trial", np.asarray(trials, dtype=np.int64)))


def _is_scalar_type(kind: pa.DataType) -> bool:
    return not (pa.types.is_nested(kind) or pa.types.is_binary(kind))


def _column_values(column: pa.ChunkedArray) -> np.ndarray:
    if pa.types.is_string(column.type) or pa.types.is_large_string(column.type):
        return np.asarray(["" if value is None else value for value in column.to_pylist()],
                          dtype=str)
    if pa.types.is_null(column.type):
        return np.full(len(column), np.nan)
    if column.null_count:
        return np.asarray(column.cast(pa.float64()).to_numpy(zero_copy_only=False))
    return np.asarray(column.to_numpy())


def _units(name: str) -> str:
    return next((units for suffix, units in UNITS_BY_SUFFIX.items() if name.endswith(suffix)),
                "1")
