"""A worker session keeps one local pool across batches, and gives what separate pools give."""

import os

import pyarrow.parquet as pq
import pytest

from coopnav.montecarlo import Backend, run_batch, worker_session


def _pid(_: object) -> int:
    return os.getpid()


def test_a_session_holds_one_pool_of_the_workers_asked_for_until_it_closes():
    with worker_session(Backend(workers=2)) as backend:
        assert backend.pool is not None
        first = set(backend.pool.map(_pid, range(8)))
        second = set(backend.pool.map(_pid, range(8)))
        # The same two processes (not this one) serve both rounds: a pool per round would
        # show up to four.
        assert os.getpid() not in first | second
        assert len(first | second) <= 2
        pool = backend.pool
    with pytest.raises(RuntimeError, match="shutdown"):
        pool.submit(_pid, 0)


def test_one_worker_and_an_open_session_pass_through():
    with worker_session(Backend(workers=1)) as backend:
        assert backend.pool is None and backend.client is None
        with worker_session(Backend(workers=2)) as outer, worker_session(outer) as inner:
            assert inner.pool is outer.pool


def test_batches_in_one_session_match_batches_on_their_own_pools(tmp_path, dead_reckoning):
    alone = run_batch(dead_reckoning, 4, tmp_path / "alone", 7, Backend(workers=2))
    with worker_session(Backend(workers=2)) as backend:
        shared = [run_batch(dead_reckoning, 4, tmp_path / f"shared-{k}", 7, backend)
                  for k in range(2)]
    expected = pq.read_table(alone.folder / "trials.parquet").sort_by("trial")
    for batch in shared:
        got = pq.read_table(batch.folder / "trials.parquet").sort_by("trial")
        assert got.column("mean_position_error_m").equals(
            expected.column("mean_position_error_m"))
