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
from coopnav.estimation._parallel import layout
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


#: What each trial is flown beside, by the suffix of its figure: ``(competitors, niceness,
#: pinned to the last core)``. The tracked trial is flown beside all three, in this order; the
#: per-vehicle one (several minutes a flight) alone and beside one competitor.
LOADS = {"idle": (0, 0, False), "loaded": (1, 0, True),
         "low_priority": (LOW_PRIORITY_COUNT, LOW_PRIORITY, False)}
MODES = {"trial_tracked": ("tracked", ("idle", "loaded", "low_priority")),
         "trial_per_vehicle": ("per-vehicle", ("idle", "loaded"))}


def _walls(mode: str, loads: tuple[str, ...], settings: BenchSettings, log: Log
           ) -> dict[str, float]:
    """Wall time (s) of one trial of ``mode`` (N = :data:`TRIAL_UAVS`) beside each of
    ``loads`` (:data:`LOADS`), one after the other, after one warm-up flight."""
    config, navigation_map = warmed_trial(TRIAL_UAVS, mode, settings.trial_duration_s,
                                          settings.trial_particles)
    walls = {}
    for load in loads:
        count, nice, pinned = LOADS[load]
        name = f"trial N={TRIAL_UAVS} {mode}" + (
            f" beside {count} competitor(s) at nice {nice}" if count else "")
        with competitors(count, nice=nice, core=last_core() if pinned else -1):
            start = time.perf_counter()
            run_trial(config, SEED, navigation_map, progress=progress_lines(name, log))
            walls[load] = time.perf_counter() - start
        log(f"  {name}: {walls[load]:.3g} s")
    return walls


def loaded_trials(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The tracked and the per-vehicle trial of :func:`coopnav.bench._flights.trials`, each
    alone and then beside one normal-priority competitor on one core; and the tracked trial
    beside :data:`LOW_PRIORITY_COUNT` competitors at niceness :data:`LOW_PRIORITY`.

    Figures: ``trial_*_idle_s`` and ``trial_*_loaded_s`` (s) and their ratios
    ``trial_*_loaded_slowdown`` (2 is a fair share of one core of two; 1 is no slowdown);
    ``trial_tracked_low_priority_s`` and its ratio to the idle tracked trial,
    ``trial_tracked_low_priority_slowdown``.
    """
    figures: dict[str, Any] = {}
    for key, (mode, loads) in MODES.items():
        walls = _walls(mode, loads, settings, log)
        for load, wall_s in walls.items():
            figures[f"{key}_{load}_s"] = wall_s
            if load != "idle":
                figures[f"{key}_{load}_slowdown"] = wall_s / walls["idle"]
    figures["loaded_settings"] = {
        "duration_s": settings.trial_duration_s, "particles": settings.trial_particles,
        "uavs": TRIAL_UAVS, "seed": SEED, "competitor_core": last_core(),
        "low_priority": {"count": LOW_PRIORITY_COUNT, "nice": LOW_PRIORITY},
        "layout": layout()}
    return figures
