"""Memory stays flat over a batch: of a finished trial, only its files remain.

Measured in this process with one worker, so the trials run here, after a warm-up batch
(numba compiled, the map cached). tracemalloc traces every numpy array of a trial, so its
peak over a batch grows with the trial count as soon as the engine keeps a trial's record
or time series (a dead-reckoning record of three UAVs over 40 s is about 190 kB). A row is
under a kilobyte, too little for that; but it is a dict holding a list, two objects the
garbage collector tracks, so keeping the rows makes the count of such objects grow by two
per trial.
"""

import gc
import tracemalloc

import numpy as np
import pytest

from coopnav.config import resolve_config
from coopnav.montecarlo import Backend, run_batch
from coopnav.montecarlo._trial import batch_config
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map

SERIAL = Backend(workers=1)
#: Trials of the short and the long batch compared (the long one three times the short).
SHORT, LONG = 3, 9
TIMESERIES = [pytest.param(False, id="table-only"), pytest.param(True, id="timeseries")]


@pytest.fixture(scope="module")
def long_flight():
    """Ten minutes of dead reckoning of two UAVs: a record of about 1.8 MB."""
    return resolve_config(None, "demo", ["estimator=dead-reckoning", "scenario.n_uavs=2",
                                         "scenario.duration_s=600"])


def _record_bytes(config):
    """Traced bytes held by one trial's record."""
    navigation_map = load_navigation_map(config.map)
    tracemalloc.start()
    try:
        record = run_trial(batch_config(config), np.random.SeedSequence(0), navigation_map)
        held = tracemalloc.get_traced_memory()[0]
        del record
    finally:
        tracemalloc.stop()
    return held


def _peak_bytes(config, trials, folder, timeseries):
    """Peak traced bytes from the first trial of a fresh batch to its consolidation (the map
    check before it is left out)."""

    def collect_after_each_trial(state):
        # What the engine holds, not how much cyclic garbage awaits the collector.
        gc.collect()
        if state.done == 0:
            tracemalloc.reset_peak()

    gc.collect()
    gc.freeze()  # each collection then scans only what the batch made, not the whole process
    tracemalloc.start()
    try:
        run_batch(config, trials, folder, backend=SERIAL, progress=collect_after_each_trial,
                  timeseries=timeseries)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        gc.unfreeze()


def _tracked_object_growth(config, trials, folder, timeseries):
    """Objects tracked by the garbage collector after the last trial, less after the first."""
    counts = []

    def count(state):
        if state.done in (1, trials):
            gc.collect()
            counts.append(len(gc.get_objects()))

    run_batch(config, trials, folder, backend=SERIAL, progress=count, timeseries=timeseries)
    return counts[-1] - counts[0]


@pytest.mark.parametrize("timeseries", TIMESERIES)
@pytest.mark.parametrize("scenario, short, long", [
    pytest.param("dead_reckoning", SHORT, LONG, id="40s"),
    pytest.param("long_flight", SHORT // 2, LONG // 2, id="600s", marks=pytest.mark.slow),
])
def test_the_peak_does_not_grow_with_the_trial_count(scenario, short, long, timeseries,
                                                     request, tmp_path):
    config = request.getfixturevalue(scenario)
    run_batch(config, 2, tmp_path / "warm-up", backend=SERIAL, timeseries=timeseries)
    record_bytes = _record_bytes(config)
    peak_short = _peak_bytes(config, short, tmp_path / "short", timeseries)
    peak_long = _peak_bytes(config, long, tmp_path / "long", timeseries)
    # Keeping the records, or their time series, would add (long - short) records.
    assert peak_long - peak_short < record_bytes, (peak_short, peak_long, record_bytes)


@pytest.mark.parametrize("timeseries", TIMESERIES)
@pytest.mark.parametrize("trials", [
    pytest.param(20, id="20-trials"),
    pytest.param(1000, id="1000-trials", marks=pytest.mark.slow),
])
def test_no_row_outlives_its_trial(dead_reckoning, trials, timeseries, tmp_path):
    run_batch(dead_reckoning, 2, tmp_path / "warm-up", backend=SERIAL, timeseries=timeseries)
    growth = _tracked_object_growth(dead_reckoning, trials, tmp_path / "batch", timeseries)
    # Keeping every row would add two objects per trial.
    assert growth < trials // 2, growth
