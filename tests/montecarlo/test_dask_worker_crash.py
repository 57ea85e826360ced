"""A Dask worker killed with SIGKILL mid-batch: the scheduler hands its trial to another
worker and the batch completes, every trial once, with the numbers of an uninterrupted batch."""

import os
import signal
import threading
import time

import pyarrow.parquet as pq
import pytest

from coopnav.config import resolve_config
from coopnav.montecarlo import Backend, run_batch

distributed = pytest.importorskip("distributed")

TRIALS = 12
SEED = 11
#: Dead reckoning of two UAVs for 400 s: about a third of a second per trial, so the batch
#: takes seconds on two workers and the kill lands while trials are in flight.
SETTINGS = ["estimator=dead-reckoning", "scenario.n_uavs=2", "scenario.duration_s=400"]
#: Parts to wait for before the kill: the batch is under way, far from its end.
PARTS_BEFORE_KILL = 2
#: Seconds to wait for them, and for the batch: worker start-up included, on a busy machine.
TIMEOUT_S = 240.0


def _rows_without_timing(folder):
    rows = pq.read_table(folder / "trials.parquet").to_pylist()
    for row in rows:
        row.pop("wall_time_s")
    return rows


# 30 s of a local cluster's start and a kill: in the slow run; the default run kills a pool's
# workers (test_crash.py) and checks Dask's numbers against the pool's (test_seeds.py).
@pytest.mark.slow
def test_a_batch_survives_a_killed_dask_worker(tmp_path):
    config = resolve_config(None, "demo", SETTINGS)
    out = tmp_path / "killed"
    outcome: dict[str, object] = {}

    def batch() -> None:
        try:
            outcome["result"] = run_batch(config, TRIALS, out, SEED,
                                          Backend(scheduler=cluster.scheduler_address))
        except BaseException as err:
            outcome["error"] = err

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}) \
            as cluster, distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
        assert len(pids) == 2
        runner = threading.Thread(target=batch, daemon=True)
        runner.start()
        deadline = time.monotonic() + TIMEOUT_S
        while len(list((out / "parts").glob("trial-*.parquet"))) < PARTS_BEFORE_KILL:
            assert runner.is_alive(), f"the batch ended before the kill: {outcome}"
            assert time.monotonic() < deadline, "no parts appeared in time"
            time.sleep(0.01)
        address, pid = next(iter(pids.items()))
        while not cluster.scheduler.workers[address].processing:  # a trial is in flight
            assert time.monotonic() < deadline, "the worker got no trial to kill"
            time.sleep(0.001)
        parts_at_kill = len(list((out / "parts").glob("trial-*.parquet")))
        os.kill(pid, signal.SIGKILL)
        runner.join(TIMEOUT_S)
        assert not runner.is_alive(), "the batch did not finish after the worker was killed"
    assert "error" not in outcome, repr(outcome.get("error"))
    assert parts_at_kill < TRIALS, "the batch finished before the kill: nothing was tested"

    rows = _rows_without_timing(out)
    trials = [row["trial"] for row in rows]
    assert sorted(trials) == list(range(TRIALS)), "a trial is missing or duplicated"
    assert all(row["error"] is None for row in rows)
    names = sorted(p.name for p in (out / "parts").glob("trial-*.parquet"))
    assert names == [f"trial-{t:06d}.parquet" for t in range(TRIALS)]

    run_batch(config, TRIALS, tmp_path / "once", SEED, Backend(workers=1))
    assert rows == _rows_without_timing(tmp_path / "once")
