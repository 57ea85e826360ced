"""Trials on a busy machine: each trial figure idle and beside CPU-bound competitors that the
bench starts and always stops (issue 18).

A user's machine runs other programs. The competitor here is the simplest: a process that
only computes, started at normal priority and pinned to one core ("one core of two taken")
or at the lowest priority (nice 19) with no core of its own. Each loaded trial is flown right
after the same trial alone, so the ratio of the two (the slowdown) comes from one spell of
the machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from coopnav.bench._flights import TRIAL_UAVS, progress_lines, warmed_trial
from coopnav.bench._scene import SEED
from coopnav.bench._settings import BenchSettings, Log
from coopnav.simulation import run_trial

#: Niceness of the low-priority competitors (the lowest priority Unix has).
LOW_PRIORITY = 19
#: Low-priority competitors beside the tracked trial (issue 18: "two low-priority CPU-bound
#: processes").
LOW_PRIORITY_COUNT = 2
#: Seconds a competitor is given to end after it is told to, before it is killed.
STOP_WAIT_S = 5.0
#: The competitor: it computes until its parent (the process id given) is gone, so even a
#: bench killed outright leaves none behind, at the niceness and on the core given.
_SPIN = """\
import os, sys
parent, nice, core = (int(arg) for arg in sys.argv[1:4])
os.nice(nice)
if core >= 0 and hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {core})
while os.getppid() == parent:
    for _ in range(100_000):
        pass
"""


def last_core() -> int:
    """The highest-numbered core this process may run on (a competitor takes it)."""
    if hasattr(os, "sched_getaffinity"):
        return max(os.sched_getaffinity(0))
    return (os.cpu_count() or 1) - 1


@contextmanager
def competitors(count: int, nice: int = 0, core: int = -1
                ) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``count`` CPU-bound processes at niceness ``nice``, pinned to ``core`` (-1: any),
    running for the block's duration; stopped when it ends, whatever the reason (an error,
    Ctrl-C)."""
    started: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(count):
            started.append(subprocess.Popen([sys.executable, "-c", _SPIN, str(os.getpid()),
                                             str(nice), str(core)],
                                            stdin=subprocess.DEVNULL,
                                            stdout=subprocess.DEVNULL))
        yield started
    finally:
        for process in started:
            process.terminate()
        deadline = time.monotonic() + STOP_WAIT_S
        for process in started:
            try:
                process.wait(max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _flight_s(mode: str, settings: BenchSettings, log: Log) -> tuple[float, float]:
    """Wall times (s) of one trial of ``mode`` (N = :data:`TRIAL_UAVS`) alone and then
    beside one competitor pinned to :func:`last_core`."""
    config, navigation_map = warmed_trial(TRIAL_UAVS, mode, settings.trial_duration_s,
                                          settings.trial_particles)
    walls = []
    for loaded in (False, True):
        name = f"trial N={TRIAL_UAVS} {mode}{' beside a competitor' if loaded else ''}"
        with competitors(1 if loaded else 0, core=last_core()):
            start = time.perf_counter()
            run_trial(config, SEED, navigation_map, progress=progress_lines(name, log))
            walls.append(time.perf_counter() - start)
        log(f"  {name}: {walls[-1]:.3g} s")
    return walls[0], walls[1]


def loaded_trials(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The tracked and the per-vehicle trial of :func:`coopnav.bench._flights.trials`, each
    alone and then beside one normal-priority competitor on one core; and the tracked trial
    beside :data:`LOW_PRIORITY_COUNT` competitors at niceness :data:`LOW_PRIORITY`.

    Figures: ``trial_*_loaded_s`` and ``trial_*_idle_s`` (s) and their ratios
    ``trial_*_loaded_slowdown`` (2 is a fair share of one core of two; 1 is no slowdown);
    ``trial_tracked_low_priority_s`` and its ratio to the idle tracked trial,
    ``trial_tracked_low_priority_slowdown``.
    """
    figures: dict[str, Any] = {}
    for key, mode in (("trial_tracked", "tracked"), ("trial_per_vehicle", "per-vehicle")):
        idle_s, loaded_s = _flight_s(mode, settings, log)
        figures[f"{key}_idle_s"] = idle_s
        figures[f"{key}_loaded_s"] = loaded_s
        figures[f"{key}_loaded_slowdown"] = loaded_s / idle_s
    config, navigation_map = warmed_trial(TRIAL_UAVS, "tracked", settings.trial_duration_s,
                                          settings.trial_particles)
    with competitors(LOW_PRIORITY_COUNT, nice=LOW_PRIORITY):
        start = time.perf_counter()
        run_trial(config, SEED, navigation_map)
        low_s = time.perf_counter() - start
    log(f"  trial N={TRIAL_UAVS} tracked beside {LOW_PRIORITY_COUNT} nice-{LOW_PRIORITY} "
        f"competitors: {low_s:.3g} s")
    figures["trial_tracked_low_priority_s"] = low_s
    figures["trial_tracked_low_priority_slowdown"] = low_s / figures["trial_tracked_idle_s"]
    figures["loaded_settings"] = {
        "duration_s": settings.trial_duration_s, "particles": settings.trial_particles,
        "uavs": TRIAL_UAVS, "seed": SEED, "competitor_core": last_core(),
        "low_priority": {"count": LOW_PRIORITY_COUNT, "nice": LOW_PRIORITY},
        "layout": os.environ.get("COOPNAV_PARALLEL", "adaptive")}
    return figures
