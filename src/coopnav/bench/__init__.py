"""``coopnav bench``: the performance figures of issue 7, each against a reference measured
in the same run, with the machine they were measured on and the targets they are judged by.

Measurements (:data:`PARTS`): the particle filter's weight kernel against its NumPy reference,
map interpolation against scipy, a filter step, a filter step with the magnetic offsets
estimated against one without, an EKF step, single trials (N = 16 tracked and
per-vehicle, N = 64 tracked), Monte Carlo throughput on 1 and 2 workers, and the start-up
time of ``coopnav run``.

The names load on first use, so the processes that time the machine's own pure-Python loop
(:mod:`coopnav.bench._scaling`) start without numba and the estimators.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from coopnav.bench._machine import describe_machine
    from coopnav.bench._run import MEASUREMENTS, PARTS, format_table, parse_parts, run_bench
    from coopnav.bench._settings import FULL, QUICK, BenchSettings
    from coopnav.bench._targets import NOT_JUDGED, TARGETS, Target, judge_targets
    from coopnav.bench._timing import (
        best_of,
        best_of_one_thread,
        mean_step_time,
        mean_step_times,
        peak_rss_mb,
    )

#: The module of each public name.
_MODULES = {
    "FULL": "coopnav.bench._settings",
    "MEASUREMENTS": "coopnav.bench._run",
    "NOT_JUDGED": "coopnav.bench._targets",
    "PARTS": "coopnav.bench._run",
    "QUICK": "coopnav.bench._settings",
    "TARGETS": "coopnav.bench._targets",
    "BenchSettings": "coopnav.bench._settings",
    "Target": "coopnav.bench._targets",
    "best_of": "coopnav.bench._timing",
    "best_of_one_thread": "coopnav.bench._timing",
    "describe_machine": "coopnav.bench._machine",
    "format_table": "coopnav.bench._run",
    "judge_targets": "coopnav.bench._targets",
    "mean_step_time": "coopnav.bench._timing",
    "mean_step_times": "coopnav.bench._timing",
    "parse_parts": "coopnav.bench._run",
    "peak_rss_mb": "coopnav.bench._timing",
    "run_bench": "coopnav.bench._run",
}

__all__ = [
    "FULL",
    "MEASUREMENTS",
    "NOT_JUDGED",
    "PARTS",
    "QUICK",
    "TARGETS",
    "BenchSettings",
    "Target",
    "best_of",
    "best_of_one_thread",
    "describe_machine",
    "format_table",
    "judge_targets",
    "mean_step_time",
    "mean_step_times",
    "parse_parts",
    "peak_rss_mb",
    "run_bench",
]


def __getattr__(name: str) -> Any:
    """Import public name ``name`` from its module."""
    if name not in _MODULES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_MODULES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_MODULES})
