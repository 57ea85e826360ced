"""One Monte Carlo trial as a table row of scalar metrics; its time series, when the batch
keeps them, goes straight to a file from the worker that flew it."""

from __future__ import annotations

import hashlib
import json
import platform
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from coopnav._environment import start_worker
from coopnav.atomic import write_dataset
from coopnav.config import Config, MapConfig
from coopnav.errors import CoopnavError
from coopnav.maps import MagneticMap
from coopnav.metrics import summarize
from coopnav.simulation import TrialRecord, run_trial
from coopnav.world import load_navigation_map

#: Summary entries that are not per-trial metrics: the seed is in its own columns.
NOT_METRICS = frozenset({"seed", "config"})


@dataclass(frozen=True)
class TrialTask:
    """What a worker needs to fly trial ``trial``: the config, the trial's own seed and the
    file to write its time series to (``None``: the batch keeps no time series).

    The worker writes ``timeseries_path`` itself, so on a Dask cluster the path must name the
    same folder on a filesystem that every worker sees.
    """

    config: Config
    config_sha256: str
    trial: int
    seed: np.random.SeedSequence
    timeseries_path: Path | None = None


def batch_config(config: Config) -> Config:
    """``config`` with the per-trial output switched off: a batch writes only its table."""
    output = config.output.model_copy(update={"timeseries": False, "plots": False,
                                              "animate": False, "particle_snapshots": 0})
    return config.model_copy(update={"output": output})


def config_sha256(config: Config) -> str:
    """sha256 of the canonical JSON of the resolved config (sorted keys, no spaces)."""
    text = json.dumps(config.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@lru_cache(maxsize=2)
def _navigation_map(map_json: str) -> MagneticMap:
    return load_navigation_map(MapConfig.model_validate_json(map_json))


def run_trial_row(task: TrialTask, single_threaded: bool = False) -> dict[str, Any]:
    """Fly ``task`` and return its row: seed, config hash, every scalar metric, wall time and
    filter events; a trial that raises gives a row with ``error`` set instead of metrics.

    With a ``timeseries_path``, the trial's time series is written there before the row is
    returned, so only the row leaves the worker.

    Raises
    ------
    CoopnavError
        The folder of ``timeseries_path`` is not there on this worker.
    """
    if single_threaded:
        start_worker()
    row: dict[str, Any] = {
        "trial": task.trial,
        "seed_entropy": int(task.seed.entropy),  # type: ignore[arg-type]
        "seed_spawn_key": list(task.seed.spawn_key),
        "config_sha256": task.config_sha256,
    }
    started = time.perf_counter()
    try:
        navigation_map = _navigation_map(task.config.map.model_dump_json())
        record = run_trial(task.config, task.seed, navigation_map)
        summary = summarize(record)
    except Exception as err:  # a failed trial is recorded, never stops the batch
        if _interrupted(err):
            raise KeyboardInterrupt from None
        row.update(wall_time_s=time.perf_counter() - started, filter_events=None,
                   error=f"{type(err).__name__}: {err}")
        return row
    if task.timeseries_path is not None:
        write_timeseries(record, task.timeseries_path)
    row.update({key: value for key, value in summary.items()
                if key not in NOT_METRICS and _is_scalar(value)})
    row["error"] = None
    return row


def _interrupted(err: BaseException) -> bool:
    """Whether ``err`` came of a Ctrl-C: a compiled function (numba) interrupted raises a
    ``SystemError`` caused by the ``KeyboardInterrupt``, which is a stop, not a failed trial."""
    seen: BaseException | None = err
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__cause__ or seen.__context__
    return False


def write_timeseries(record: TrialRecord, path: Path) -> Path:
    """Write the time series of ``record`` to ``path`` (netCDF, atomically).

    Raises
    ------
    CoopnavError
        The folder of ``path`` is not there: on a Dask cluster, the batch folder is not on a
        filesystem this worker sees.
    """
    # coopnav.results brings matplotlib (for its plots): only batches keeping time series pay.
    from coopnav.results import timeseries_dataset

    if not path.parent.is_dir():
        raise CoopnavError(f"--timeseries: folder {path.parent} is not there on host "
                           f"{platform.node()}; every worker must see the --out folder at the "
                           "same path (a shared filesystem)")
    return write_dataset(timeseries_dataset(record), path)


def _is_scalar(value: object) -> bool:
    return value is None or isinstance(value, int | float)
