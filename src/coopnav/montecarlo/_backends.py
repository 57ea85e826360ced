"""Where trials run: in this process, a local process pool, or a Dask cluster.

Every backend yields the rows of finished trials in the order they finish; the rows depend
only on the tasks, never on the backend or the worker count.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

from coopnav import _environment
from coopnav.errors import CoopnavError
from coopnav.montecarlo._trial import TrialTask, run_trial_row

#: Most local worker processes: a bound that keeps a typo from forking thousands.
MAX_WORKERS = 1024


@dataclass(frozen=True)
class Backend:
    """How to run a batch: ``workers`` local processes (1: in this process; None: one per
    core), or Dask: an existing scheduler at ``scheduler`` (``tcp://HOST:PORT``) or, with
    ``local_cluster``, a ``LocalCluster`` of ``workers`` single-threaded processes."""

    workers: int | None = None
    scheduler: str | None = None
    local_cluster: bool = False
    #: An open Dask client (see :func:`worker_session`): batches submit to it and leave it open.
    client: Any = field(default=None, compare=False, repr=False)
    #: An open local process pool (see :func:`worker_session`), used the same way.
    pool: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.scheduler is not None and self.local_cluster:
            raise CoopnavError("--scheduler and --cluster local exclude each other; pick one")
        if self.workers is not None and not 1 <= self.workers <= MAX_WORKERS:
            raise CoopnavError(f"--workers {self.workers}: must be between 1 and {MAX_WORKERS}")
        if self.scheduler is not None and not self.scheduler.strip():
            raise CoopnavError("--scheduler '': give the scheduler's address, tcp://HOST:PORT")

    @property
    def worker_count(self) -> int:
        """Local workers: ``workers``, or the number of cores."""
        return self.workers or os.cpu_count() or 1

    def describe(self) -> str:
        """One line naming the backend, for the progress display."""
        if self.scheduler is not None:
            return f"dask scheduler {self.scheduler}"
        kind = "dask LocalCluster" if self.local_cluster else "process pool"
        return f"{kind}, {self.worker_count} workers"


def run_tasks(tasks: Sequence[TrialTask], backend: Backend) -> Iterator[dict[str, Any]]:
    """The rows of ``tasks`` as they finish, on ``backend``."""
    if not tasks:
        return iter(())
    if backend.scheduler is not None or backend.local_cluster:
        return _dask_rows(tasks, backend)
    if backend.pool is None and backend.worker_count == 1:
        return (run_trial_row(task) for task in tasks)
    return _pool_rows(tasks, backend)


def _pool_rows(tasks: Sequence[TrialTask], backend: Backend) -> Iterator[dict[str, Any]]:
    with worker_session(backend, len(tasks)) as session:
        with _children_ignore_interrupts():
            futures = [session.pool.submit(run_trial_row, task) for task in tasks]
        for future in as_completed(futures):
            yield future.result()


def _open_pool(workers: int) -> ProcessPoolExecutor:
    # 'spawn': a forked child would inherit numba's thread pool and locks from this process.
    # The initializer's module imports no numba, so it runs before numba starts.
    return ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_environment.start_worker)


@contextmanager
def _children_ignore_interrupts() -> Iterator[None]:
    """Processes started inside (the pool starts its workers as tasks are submitted) inherit
    a blocked SIGINT: a Ctrl-C at a terminal, sent to the whole process group, reaches only
    the batch's own process, which stops the batch cleanly and then the workers. A SIGINT
    that comes meanwhile is delivered on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop the pool's workers now, the trials they fly abandoned (a rerun flies them)."""
    # The executor's own shutdown waits for the running trials; it has no public way to stop
    # its workers before Python 3.14 (terminate_workers).
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join()
    pool.shutdown(cancel_futures=True)


@contextmanager
def worker_session(backend: Backend, tasks: int | None = None) -> Iterator[Backend]:
    """``backend`` with its workers held open across many batches, so a study of many cases
    starts them once (a worker process takes seconds to import coopnav and load numba's
    cache): a Dask client (and LocalCluster), or a local process pool when ``backend`` has
    more than one worker; a one-worker backend as it is. ``tasks``: the most trials the
    session runs, if known (no more processes than that start).

    Raises
    ------
    CoopnavError
        The scheduler cannot be reached.
    """
    if backend.client is not None or backend.pool is not None:
        yield backend
        return
    if backend.scheduler or backend.local_cluster:
        client, cluster = _connect(backend)
        try:
            yield replace(backend, client=client)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return
    if backend.worker_count == 1:
        yield backend
        return
    pool = _open_pool(min(backend.worker_count, tasks or backend.worker_count))
    try:
        yield replace(backend, pool=pool)
    except KeyboardInterrupt:
        _stop_pool(pool)
        raise
    finally:
        pool.shutdown(cancel_futures=True)


#: How to install what ``--scheduler`` and ``--cluster`` need (the README's extra).
DASK_INSTALL = "pip install 'coopnav[dask]'"


def _connect(backend: Backend) -> tuple[Any, Any]:
    option = "--scheduler" if backend.scheduler is not None else "--cluster local"
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:
        raise CoopnavError(f"{option} needs Dask's distributed, which is not installed "
                           f"({err}); install the dask extra: {DASK_INSTALL}") from None

    if backend.scheduler is not None:
        _check_address(backend.scheduler)
        try:
            client = Client(backend.scheduler, timeout="30s")
        except OSError as err:
            raise CoopnavError(f"--scheduler {backend.scheduler}: cannot connect ({err})") from None
        # The function's module imports no numba: a worker that has not flown a trial yet
        # gets the settings before numba starts.
        client.run(_environment.start_worker)
        return client, None
    # Its errors are shown, not its warnings (a batch stopped by Ctrl-C cancels its tasks,
    # and every worker would warn of each).
    cluster = LocalCluster(n_workers=backend.worker_count, threads_per_worker=1,
                           processes=True, dashboard_address=None, silence_logs=logging.ERROR,
                           env=_environment.worker_environ())
    client = Client(cluster)
    # A pool's workers ignore a Ctrl-C (they inherit a blocked SIGINT); the cluster's too.
    client.run(_environment.ignore_interrupts)
    return client, cluster


def _check_address(address: str) -> None:
    """Refuse a scheduler address that is no address, before any Client starts: a Client that
    fails on one stays dask's default scheduler and breaks later dask computations."""
    from distributed.comm.addressing import get_address_host_port, parse_address
    from distributed.comm.registry import get_backend

    try:
        scheme, _ = parse_address(address, strict=False)
        get_backend(scheme)
        get_address_host_port(address)
    except ValueError as err:
        raise CoopnavError(f"--scheduler {address}: not a scheduler address ({err}); "
                           "expected tcp://HOST:PORT") from None


def _dask_rows(tasks: Sequence[TrialTask], backend: Backend) -> Iterator[dict[str, Any]]:
    from distributed import as_completed as dask_completed

    with worker_session(backend) as session:
        futures = [session.client.submit(run_trial_row, task, True, pure=False)
                   for task in tasks]
        try:
            for future in dask_completed(futures):
                yield future.result()
                future.release()
        finally:
            for future in futures:
                future.cancel()
