"""A Monte Carlo batch: T trials of one config, resumable, on any backend."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coopnav.config import Config
from coopnav.errors import CoopnavError
from coopnav.montecarlo._backends import Backend, run_tasks
from coopnav.montecarlo._store import TrialStore
from coopnav.montecarlo._trial import TrialTask, batch_config, config_sha256
from coopnav.world import check_flight_fits, load_navigation_map

#: Seconds between rewrites of ``trials.parquet`` while a batch runs (the parts are on disk
#: from the moment each trial ends; the table is only their consolidation).
CONSOLIDATE_EVERY_S = 30.0
#: Largest root seed: it is stored as a 64-bit integer column.
MAX_SEED = 2**63 - 1
#: Most trials in one batch: one part file each, and the trial seeds are spawned up front.
MAX_TRIALS = 1_000_000


@dataclass(frozen=True)
class BatchProgress:
    """Where a batch stands: trials finished (failed included), failed, and the total."""

    done: int
    failed: int
    total: int


@dataclass(frozen=True)
class BatchResult:
    """A finished batch: its folder, trials run now, skipped (on disk already) and failed."""

    folder: Path
    ran: int
    skipped: int
    failed: int
    summary: dict[str, Any]

    @property
    def on_disk(self) -> int:
        """Trials the folder holds, this call's and any beyond the count asked for."""
        return int(self.summary["trials_done"] + self.summary["trials_failed"])


class BatchInterrupted(KeyboardInterrupt):
    """A batch stopped by an interrupt (Ctrl-C, or a signal turned into one) after its
    finished trials were consolidated: ``result`` is the batch so far, its table and
    ``summary.json`` cover every trial on disk."""

    def __init__(self, result: BatchResult) -> None:
        super().__init__(f"batch in {result.folder} interrupted")
        self.result = result


def trial_seeds(seed: int, trials: int) -> list[np.random.SeedSequence]:
    """Seed of every trial: child ``i`` of ``SeedSequence(seed)``, whatever ``trials`` is."""
    return np.random.SeedSequence(seed).spawn(trials)


def run_batch(config: Config, trials: int, out: Path, seed: int = 0,
              backend: Backend | None = None,
              progress: Callable[[BatchProgress], None] | None = None,
              timeseries: bool = False) -> BatchResult:
    """Fly trials ``0..trials-1`` of ``config`` into the folder ``out``.

    Trials with a part in ``out`` already are skipped, so a rerun resumes a killed batch; the
    table and ``summary.json`` hold every trial in the folder. ``progress`` is called once
    before the first trial and after each. An interrupt (:class:`KeyboardInterrupt`) stops
    the batch: the table and ``summary.json`` are rewritten from the parts on disk, and
    :class:`BatchInterrupted` is raised with the batch so far; a rerun resumes it.

    With ``timeseries``, each trial flown in this call also writes its time series as
    ``out/timeseries/trial-NNNNNN.nc``, from the worker that flew it (on a Dask cluster,
    ``out`` must be on a filesystem every worker sees at the same path). The flag is not
    part of what the folder holds: a batch resumes with or without it, and a trial on disk
    already is not flown again, so it gets no time series.

    Raises
    ------
    CoopnavError
        A bad trial count or seed, a map smaller than the flight, ``out`` holding a batch of
        another config or seed, or (``timeseries``) a worker that does not see ``out``.
    """
    if not 1 <= trials <= MAX_TRIALS:
        raise CoopnavError(f"--trials {trials}: must be between 1 and {MAX_TRIALS:,}")
    if not 0 <= seed <= MAX_SEED:
        raise CoopnavError(f"--seed {seed}: must be between 0 and {MAX_SEED}")
    backend = backend or Backend()
    config = batch_config(config)
    check_flight_fits(config, load_navigation_map(config.map), "map.path")
    digest = config_sha256(config)
    store = TrialStore(out)
    store.open(config, digest, seed)
    finished = store.finished()
    if timeseries:
        store.timeseries.mkdir(exist_ok=True)
    tasks = [TrialTask(config, digest, i, child, store.timeseries_path(i) if timeseries else None)
             for i, child in enumerate(trial_seeds(seed, trials)) if i not in finished]
    done = trials - len(tasks)
    failed = 0
    if progress:
        progress(BatchProgress(done, failed, trials))
    last_written = time.monotonic()
    try:
        for row in run_tasks(tasks, backend):
            store.write_part(row)
            done += 1
            failed += row["error"] is not None
            if progress:
                progress(BatchProgress(done, failed, trials))
            if time.monotonic() - last_written > CONSOLIDATE_EVERY_S:
                store.consolidate()
                last_written = time.monotonic()
    except KeyboardInterrupt as interrupt:
        skipped = trials - len(tasks)
        so_far = BatchResult(store.folder, done - skipped, skipped, failed, store.consolidate())
        raise BatchInterrupted(so_far) from interrupt
    summary = store.consolidate()
    return BatchResult(store.folder, len(tasks), trials - len(tasks), failed, summary)
