"""The sizes of a benchmark run: the full suite of issue 7, or the reduced ``--quick`` one."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: Where a measurement sends its progress lines (stderr from the command line).
Log = Callable[[str], None]


@dataclass(frozen=True)
class BenchSettings:
    """How much work each measurement does; recorded in the JSON next to its figures.

    Attributes
    ----------
    quick
        True for the reduced CI set, whose figures are not judged against the targets.
    kernel_particles, kernel_uavs
        Particles ``M`` and UAVs ``N`` of the weight-kernel measurement.
    kernel_repeats, kernel_budget_s
        Least timed calls of each kernel measurement, and the time (s) up to which more
        are made; the best one counts.
    interp_points
        Points of the map-interpolation measurement.
    filter_particles, filter_steps
        Particles of the filter-step measurement and steps averaged over.
    offsets_steps
        Steps averaged over in the offsets measurement (the filter with and without offset
        states, at ``filter_particles``, taking turns).
    ekf_uavs, ekf_steps
        Group size of the EKF-step measurement and steps averaged over.
    trial_duration_s, trial_particles
        Flight time (s) and particles per filter of the single-trial measurements.
    mc_trials, mc_uavs, mc_duration_s, mc_particles
        The Monte Carlo batch flown with 1 and with 2 workers.
    mc_rounds
        Times the 1- and 2-worker Monte Carlo batches are flown, taking turns; the fastest
        round of each counts.
    startup_runs
        ``coopnav run`` launches; the last one's wall time is the start-up figure.
    breakdown_duration_s
        Flight time (s) of the per-vehicle trial whose compiled calls are timed.
    """

    quick: bool
    kernel_particles: int
    kernel_uavs: int
    kernel_repeats: int
    kernel_budget_s: float
    interp_points: int
    filter_particles: int
    filter_steps: int
    offsets_steps: int
    ekf_uavs: int
    ekf_steps: int
    trial_duration_s: float
    trial_particles: int
    mc_trials: int
    mc_uavs: int
    mc_duration_s: float
    mc_particles: int
    mc_rounds: int
    startup_runs: int
    breakdown_duration_s: float


#: The suite of issue 7: the sizes its targets are set for.
FULL = BenchSettings(
    quick=False, kernel_particles=10_000, kernel_uavs=16, kernel_repeats=7,
    kernel_budget_s=1.0,
    interp_points=2_000_000, filter_particles=10_000, filter_steps=100, offsets_steps=1000,
    ekf_uavs=16, ekf_steps=200, trial_duration_s=3600.0, trial_particles=10_000, mc_trials=8,
    mc_uavs=4, mc_duration_s=600.0, mc_particles=2000, mc_rounds=5, startup_runs=2,
    breakdown_duration_s=300.0,
)
#: ``--quick``: the same measurements, small enough for CI on a busy 2-core machine.
QUICK = BenchSettings(
    quick=True, kernel_particles=10_000, kernel_uavs=16, kernel_repeats=3,
    kernel_budget_s=0.05,
    interp_points=200_000, filter_particles=10_000, filter_steps=20, offsets_steps=100,
    ekf_uavs=16, ekf_steps=50,
    trial_duration_s=60.0, trial_particles=1000, mc_trials=4, mc_uavs=4, mc_duration_s=30.0,
    mc_particles=500, mc_rounds=1, startup_runs=2, breakdown_duration_s=10.0,
)
