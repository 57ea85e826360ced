"""Where a per-vehicle trial's time goes: the filters' compiled calls timed inside a flight.

The trial figure says how long a flight takes; :func:`coopnav.bench._cases.kernel_floor` says
how long its kernels take alone, warm and at their best. Between the two lie the kernels as
they run in the trial (the particles of 16 filters coming back from memory, the other core's
load at the time) and everything else of the loop. Here a per-vehicle flight is flown with
every call of the filters' compiled kernels timed, so the share of each is measured in the
same run as the wall time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from coopnav.bench._flights import TRIAL_UAVS, warmed_trial
from coopnav.bench._scene import SEED
from coopnav.bench._settings import BenchSettings, Log
from coopnav.estimation._parallel import chosen_layout
from coopnav.estimation.backends import BACKENDS
from coopnav.estimation.ekf import RangingEKF
from coopnav.simulation import run_trial

#: The calls timed, by part: the attribute (of a module, class or object) each is called
#: through: the particle filters' compiled loops, and the EKF's whole step (the compiled
#: predict and update, and the covariance analysis of its error that gamma's walk follows,
#: docs/method.md section 4).
TIMED: dict[str, tuple[tuple[object, str], ...]] = {
    "propagate": ((BACKENDS["numba"], "propagate"),),
    "weigh": ((BACKENDS["numba"], "log_likelihood"),),
    "normalize": ((BACKENDS["numba"], "normalize"),),
    "ekf": ((RangingEKF, "predict_and_update"),),
}
#: Seconds in the hour the figures are scaled to.
HOUR_S = 3600.0


@contextmanager
def timed_calls(places: dict[str, tuple[tuple[object, str], ...]]
                ) -> Iterator[dict[str, list[float]]]:
    """Time every call made through the module attributes of ``places`` while in the block.

    Yields ``{part: [wall time of each call, s]}``, filled as the calls happen. Each
    attribute holds a timing wrapper in the block and its own function again after it,
    whatever happens inside.
    """
    times: dict[str, list[float]] = {part: [] for part in places}
    originals = [(module, name, getattr(module, name)) for entries in places.values()
                 for module, name in entries]
    try:
        for part, entries in places.items():
            for module, name in entries:
                setattr(module, name, _timer(getattr(module, name), times[part]))
        yield times
    finally:
        for module, name, function in originals:
            setattr(module, name, function)


def _timer(function: Callable[..., Any], into: list[float]) -> Callable[..., Any]:
    def timed(*args: Any) -> Any:
        start = time.perf_counter()
        result = function(*args)
        into.append(time.perf_counter() - start)
        return result

    return timed


def trial_breakdown(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """A per-vehicle flight of ``breakdown_duration_s`` (N = 16, the trials' particles) with
    the filters' compiled calls timed (:data:`TIMED`), one filter at a time on numba's
    threads (the ``kernel`` layout of :mod:`coopnav.estimation._parallel`), so that no two
    timed calls overlap.

    Figures, each scaled to an hour of flight: the wall time, the time in each part's calls,
    and the rest (the wall time less the parts: the filters' Python, the packet stores, the
    simulation loop, and the timing wrappers themselves, well under a microsecond a call);
    and each part's median call, in microseconds.
    """
    duration_s = settings.breakdown_duration_s
    particles = settings.trial_particles
    config, navigation_map = warmed_trial(TRIAL_UAVS, "per-vehicle", duration_s, particles)
    log(f"  per-vehicle flight of {duration_s:g} s, calls timed")
    with chosen_layout("kernel"), timed_calls(TIMED) as times:
        start = time.perf_counter()
        run_trial(config, SEED, navigation_map)
        wall_s = time.perf_counter() - start
    scale = HOUR_S / duration_s
    totals = {part: scale * sum(calls) for part, calls in times.items()}
    rest = scale * wall_s - sum(totals.values())
    figures: dict[str, Any] = {"breakdown_wall_s_per_h": scale * wall_s}
    for part, calls in times.items():
        figures[f"breakdown_{part}_s_per_h"] = totals[part]
        figures[f"breakdown_{part}_median_us"] = 1e6 * float(np.median(calls)) if calls else 0.0
    figures["breakdown_rest_s_per_h"] = rest
    log("  per hour: " + ", ".join(f"{part} {total:.3g} s" for part, total in totals.items())
        + f", rest {rest:.3g} s of {scale * wall_s:.3g} s")
    figures["breakdown_settings"] = {
        "duration_s": duration_s, "particles": particles, "uavs": TRIAL_UAVS,
        "mode": "per-vehicle", "seed": SEED,
        "calls": {part: len(calls) for part, calls in times.items()},
    }
    return figures
