"""The parallel layouts: the same numbers in every layout, for every thread count and threading
layer; the pool's and the governor's behaviour on their own."""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import threading
from collections.abc import Iterator

import numba
import numpy as np
import pytest

from coopnav.config import resolve_config
from coopnav.errors import CoopnavError
from coopnav.estimation import _parallel
from coopnav.estimation._parallel import (
    LAYOUT_VARIABLE,
    FilterPool,
    ThreadGovernor,
    chosen_layout,
    filter_governor,
    filter_pool,
    layout,
)
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map

#: A short trial of each mode, N = 4 with a UAV loss (the pool's filters change) and link
#: loss, and a digest of everything the estimators produced.
_DIGEST = """
import hashlib, numba
from coopnav.config import resolve_config
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map
digests = []
for mode in ("per-vehicle", "tracked"):
    config = resolve_config(None, "demo", [
        "scenario.n_uavs=4", "scenario.duration_s=20", "filter.particles=1100",
        f"filter.mode='{mode}'", "output.timeseries=false", "output.plots=false",
        "output.particle_snapshots=0", "faults.uav_loss=[{uav=2, time_s=8}]",
        "comms.loss_probability=0.2"])
    record = run_trial(config, 5, load_navigation_map(config.map))
    digest = hashlib.sha1()
    for values in (record.estimate, record.filter_estimate, record.ess):
        digest.update(values.tobytes())
    digests.append(digest.hexdigest())
print(numba.get_num_threads(), numba.threading_layer(), *digests)
"""


def _digests(**environ: str) -> list[str]:
    env = {**os.environ, **environ}
    done = subprocess.run([sys.executable, "-c", _DIGEST], env=env, capture_output=True,
                          text=True, check=False, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    threads, layer, *digests = done.stdout.split()
    assert threads == environ.get("NUMBA_NUM_THREADS", threads)
    assert layer == environ.get("NUMBA_THREADING_LAYER", layer)
    return digests


@pytest.fixture(scope="module")
def one_thread_digests() -> list[str]:
    return _digests(NUMBA_NUM_THREADS="1", COOPNAV_PARALLEL="single")


@pytest.mark.parametrize("environ", [
    {"NUMBA_NUM_THREADS": "2", "COOPNAV_PARALLEL": "adaptive"},
    {"NUMBA_NUM_THREADS": "4", "COOPNAV_PARALLEL": "adaptive"},
    {"NUMBA_NUM_THREADS": "2", "COOPNAV_PARALLEL": "kernel"},
    {"NUMBA_NUM_THREADS": "2", "NUMBA_THREADING_LAYER": "workqueue"},
])
def test_every_layout_and_thread_count_gives_one_threads_numbers(environ, one_thread_digests):
    assert _digests(**environ) == one_thread_digests


@pytest.mark.slow
@pytest.mark.parametrize("threads", ["1", "2", "4"])
@pytest.mark.parametrize("chosen", ["adaptive", "kernel", "single"])
@pytest.mark.parametrize("layer", ["omp", "workqueue"])
def test_the_whole_matrix_gives_one_threads_numbers(threads, chosen, layer,
                                                    one_thread_digests):
    assert _digests(NUMBA_NUM_THREADS=threads, COOPNAV_PARALLEL=chosen,
                    NUMBA_THREADING_LAYER=layer) == one_thread_digests


def _tracked(**overrides: str) -> np.ndarray:
    config = resolve_config(None, "demo", [
        "scenario.n_uavs=4", "scenario.duration_s=30", "filter.particles=1500",
        "filter.mode='tracked'", "output.timeseries=false", "output.plots=false",
        "output.particle_snapshots=0", *(f"{k}={v}" for k, v in overrides.items())])
    record = run_trial(config, 3, load_navigation_map(config.map))
    return np.concatenate([record.estimate.ravel(), record.filter_estimate.ravel()])


def test_a_governor_that_switches_at_every_step_keeps_the_numbers(monkeypatch):
    with chosen_layout("kernel"):
        expected = _tracked()
    governors: list[ThreadGovernor] = []

    def restless() -> ThreadGovernor:
        governor = ThreadGovernor((2, 1))
        governors.append(governor)
        return governor

    # Every step a probe of one step, always taken: the count flips at every step.
    monkeypatch.setattr(_parallel, "PROBE_STEPS", 1)
    monkeypatch.setattr(_parallel, "PROBE_MIN_S", 0.0)
    monkeypatch.setattr(_parallel, "FIRST_PROBE_GAP_S", 0.0)
    monkeypatch.setattr(_parallel, "LONGEST_PROBE_GAP_S", 0.0)
    monkeypatch.setattr(_parallel, "SWITCH_SHARE", 1e9)
    monkeypatch.setattr("coopnav.estimation.cooperative.filter_governor", restless)
    got = _tracked()
    assert governors[-1].switches > 20
    np.testing.assert_array_equal(got, expected)


# -- the governor, on a clock of its own -------------------------------------------------------


class _Clock:
    """A stand-in for :mod:`time` whose ``perf_counter`` moves only when told."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch) -> _Clock:
    fake = _Clock()
    monkeypatch.setattr(_parallel, "time", fake)
    return fake


def _fly(governor: ThreadGovernor, clock: _Clock, steps: int, seconds: dict[int, float]
         ) -> list[int]:
    """``steps`` filter steps, each taking ``seconds[threads]``; the thread count of each."""
    used = []
    for _ in range(steps):
        with governor.steps(1):
            used.append(numba.get_num_threads())
            clock.now += seconds[used[-1]]
    return used


#: Seconds a filter step takes on 2 threads and on 1: alone, and beside another program
#: (where the threads wait for their turn).
IDLE = {2: 0.0010, 1: 0.0017}
BUSY = {2: 0.0030, 1: 0.0018}


def test_on_an_idle_machine_the_threads_stay_and_probes_thin_out(clock):
    governor = ThreadGovernor((2, 1))
    used = _fly(governor, clock, 20_000, IDLE)
    assert governor.current == 0 and governor.switches == 0
    single = [k for k, threads in enumerate(used) if threads == 1]
    probes = [k for k in single if k - 1 not in single]
    # Each probe of one thread ends early, clearly slower; further and further apart, up to
    # the longest gap.
    assert len(single) == len(probes) * _parallel.EARLY_STEPS
    gaps = np.diff(probes) * IDLE[2]
    assert all(np.diff(gaps) > 0)
    assert gaps[-1] <= _parallel.LONGEST_PROBE_GAP_S + _parallel.PROBE_MIN_S
    assert len(single) < 0.05 * len(used)


def test_on_a_busy_machine_one_thread_is_taken_and_threads_seldom_probed(clock):
    governor = ThreadGovernor((2, 1))
    used = _fly(governor, clock, 20_000, BUSY)
    assert governor.choices[governor.current] == 1
    first_single = used.index(1)
    assert first_single * BUSY[2] <= 1.1 * _parallel.FIRST_PROBE_GAP_S
    # Probes of threads end early once they are clearly slower.
    threads_after = [k for k in range(first_single, len(used)) if used[k] == 2]
    probes = [k for k in threads_after if k - 1 not in threads_after]
    assert len(threads_after) <= _parallel.EARLY_STEPS * len(probes)
    assert len(threads_after) < 0.01 * len(used)


def test_load_that_starts_and_ends_is_followed(clock):
    governor = ThreadGovernor((2, 1))
    _fly(governor, clock, 20_000, IDLE)
    busy = _fly(governor, clock, 300, BUSY)
    # The slowdown itself brings a probe: one thread after two probes' steps at most.
    assert busy[-1] == 1 and busy.index(1) <= 2 * _parallel.PROBE_STEPS
    idle = _fly(governor, clock, 20_000, IDLE)
    back = idle.index(2)
    assert idle[back:].count(1) < 0.05 * len(idle)
    assert back * IDLE[1] <= _parallel.LONGEST_PROBE_GAP_S + _parallel.PROBE_MIN_S


def test_a_governor_of_one_count_runs_every_step_on_it(clock):
    governor = ThreadGovernor((1,))
    assert _fly(governor, clock, 100, BUSY) == [1] * 100
    with pytest.raises(ValueError, match="at least 1"):
        ThreadGovernor((2, 0))


def test_the_layouts_choose_the_governors(monkeypatch):
    threads = numba.get_num_threads()
    for name, choices in (("adaptive", (threads, 1) if threads > 1 else (1,)),
                          ("kernel", (threads,)), ("single", (1,))):
        with chosen_layout(name):
            assert filter_governor().choices == choices
    monkeypatch.setenv(LAYOUT_VARIABLE, "fast")
    with pytest.raises(CoopnavError, match="COOPNAV_PARALLEL='fast' is not a layout"):
        layout()
    monkeypatch.delenv(LAYOUT_VARIABLE)
    assert layout() == "adaptive"
    with pytest.raises(ValueError, match="not a layout"), chosen_layout("fast"):
        pass
    assert LAYOUT_VARIABLE not in os.environ


# -- the pool ----------------------------------------------------------------------------------


@contextlib.contextmanager
def _started_layer() -> Iterator[None]:
    """numba's threading layer started (the pool runs serially before)."""
    from coopnav.estimation import _vector_math

    _vector_math.standard_normals(np.uint64(1), np.empty((1, 4)))
    yield


def test_the_pool_calls_every_item_once_on_one_numba_thread_each():
    seen: list[tuple[int, str, int]] = []
    lock = threading.Lock()
    gate = threading.Barrier(2, timeout=10)

    def work(item: int) -> None:
        if item < 2:
            gate.wait()  # two items at once: the pool's threads really share the work
        with lock:
            seen.append((item, threading.current_thread().name, numba.get_num_threads()))

    threads_before = numba.get_num_threads()
    with _started_layer():
        FilterPool(3).map(work, list(range(40)))
    assert sorted(item for item, _, _ in seen) == list(range(40))
    assert len({name for _, name, _ in seen}) >= 2
    assert {threads for _, _, threads in seen} == {1}
    assert numba.get_num_threads() == threads_before


def test_the_pool_raises_a_tasks_error_after_every_task_has_ended():
    done: list[int] = []

    def work(item: int) -> None:
        if item == 3:
            raise RuntimeError("task 3 failed")
        done.append(item)

    with _started_layer(), pytest.raises(RuntimeError, match="task 3 failed"):
        FilterPool(3).map(work, list(range(12)))
    assert sorted(done) == [i for i in range(12) if i != 3]


def test_pools_follow_the_layout_and_numbas_threads():
    threads = numba.get_num_threads()
    with chosen_layout("adaptive"):
        assert filter_pool(16).width == (threads + 1 if threads > 1 else 1)
        assert filter_pool(2).width == min(2, threads + 1) if threads > 1 else 1
        assert filter_pool(16).kernel_threads == 1
    with chosen_layout("kernel"):
        assert (filter_pool(16).width, filter_pool(16).kernel_threads) == (1, threads)
    with chosen_layout("single"):
        assert (filter_pool(16).width, filter_pool(16).kernel_threads) == (1, 1)
    with pytest.raises(ValueError, match="runs each task's kernels on one"):
        FilterPool(3, kernel_threads=2)


def test_a_probe_that_is_not_clearly_slower_runs_its_full_length(clock):
    governor = ThreadGovernor((2, 1))
    used = _fly(governor, clock, 5000, {2: 0.001, 1: 0.00105})
    assert governor.switches == 0
    single = [k for k, threads in enumerate(used) if threads == 1]
    probes = [k for k in single if k - 1 not in single]
    length = max(_parallel.PROBE_STEPS, math.ceil(_parallel.PROBE_MIN_S / 0.00105))
    assert len(single) == len(probes) * length
