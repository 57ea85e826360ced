"""Timing and memory primitives of the benchmark: best-of-R (on all numba threads or one),
mean per step (of one stepper, or of several taking turns), peak RSS."""

from __future__ import annotations

import resource
import sys
import time
from collections.abc import Callable, Sequence

import numba

#: ``ru_maxrss`` units per MiB: kibibytes on Linux, bytes on macOS (getrusage(2)).
RSS_UNITS_PER_MB = 1024 * 1024 if sys.platform == "darwin" else 1024
#: Most timed calls of one :func:`best_of`, whatever its budget.
MAX_CALLS = 10_000


def best_of(func: Callable[[], object], repeats: int, budget_s: float = 0.0) -> float:
    """Shortest wall time of ``repeats`` calls of ``func``, s, after one untimed warm-up call;
    more calls while the timed ones have taken less than ``budget_s`` in all (up to
    :data:`MAX_CALLS`).

    The warm-up leaves numba's compilation (or cache load) and cold caches out; the minimum
    is the least disturbed call on a shared machine, and a budget gives a call of a fraction
    of a millisecond hundreds of chances to run undisturbed, where a few calls can all fall
    in one busy moment of the other core.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    func()
    best = float("inf")
    spent = 0.0
    calls = 0
    while calls < repeats or (spent < budget_s and calls < MAX_CALLS):
        start = time.perf_counter()
        func()
        elapsed = time.perf_counter() - start
        best = min(best, elapsed)
        spent += elapsed
        calls += 1
    return best


def best_of_one_thread(func: Callable[[], object], repeats: int, budget_s: float = 0.0
                       ) -> float:
    """:func:`best_of` with numba on one thread; its thread count is restored afterwards."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return best_of(func, repeats, budget_s)
    finally:
        numba.set_num_threads(threads)


def mean_step_time(step: Callable[[int], object], steps: int) -> float:
    """Mean wall time of ``step(1) .. step(steps)``, s, after an untimed ``step(0)``.

    For steps that move a state along (a filter), where repeating one call is not possible.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    step(0)
    start = time.perf_counter()
    for k in range(1, steps + 1):
        step(k)
    return (time.perf_counter() - start) / steps


def mean_step_times(steps: Sequence[Callable[[int], object]], count: int) -> list[float]:
    """Mean wall time of ``step(1) .. step(count)`` of each of ``steps``, s, after an untimed
    ``step(0)`` of each; the steps take turns, step k of every one before step k + 1 of any.

    For comparing steps that move a state along on a busy machine: a spell of load there
    falls on all of them alike, where timing one after the other would put it on one.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    for step in steps:
        step(0)
    totals = [0.0] * len(steps)
    for k in range(1, count + 1):
        for i, step in enumerate(steps):
            start = time.perf_counter()
            step(k)
            totals[i] += time.perf_counter() - start
    return [total / count for total in totals]


def peak_rss_mb(who: int = resource.RUSAGE_SELF) -> float:
    """Peak resident set size so far, MiB: of this process (``RUSAGE_SELF``) or of the largest
    of its children that have ended and been waited for (``RUSAGE_CHILDREN``)."""
    return resource.getrusage(who).ru_maxrss / RSS_UNITS_PER_MB
