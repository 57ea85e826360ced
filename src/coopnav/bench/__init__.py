"""``coopnav bench``: the performance figures of issue 7, each against a reference measured
in the same run, with the machine they were measured on and the targets they are judged by.

Measurements (:data:`PARTS`): the particle filter's weight kernel against its NumPy reference,
map interpolation against scipy, a filter step, an EKF step, single trials (N = 16 tracked and
per-vehicle, N = 64 tracked), Monte Carlo throughput on 1 and 2 workers, and the start-up
time of ``coopnav run``.
"""

from coopnav.bench._machine import describe_machine
from coopnav.bench._run import MEASUREMENTS, PARTS, format_table, parse_parts, run_bench
from coopnav.bench._settings import FULL, QUICK, BenchSettings
from coopnav.bench._targets import NOT_JUDGED, TARGETS, Target, judge_targets
from coopnav.bench._timing import best_of, best_of_one_thread, mean_step_time, peak_rss_mb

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
    "parse_parts",
    "peak_rss_mb",
    "run_bench",
]
