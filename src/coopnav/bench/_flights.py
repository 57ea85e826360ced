"""The whole-flight measurements: single trials, the accuracy bound of a flight, Monte Carlo
throughput, start-up time.

As in :mod:`coopnav.bench._cases`, each function is one measurement holding the only call of
what it measures, and returns its figures with the settings they were measured with.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pyarrow.parquet as pq

from coopnav.bench._scaling import two_process_scaling
from coopnav.bench._scene import SEED
from coopnav.bench._settings import BenchSettings, Log
from coopnav.bench._timing import peak_rss_mb
from coopnav.bounds import trial_bound
from coopnav.config import Config, resolve_config
from coopnav.maps import MagneticMap
from coopnav.montecarlo import Backend, run_batch, worker_session
from coopnav.seeding import stream
from coopnav.simulation import run_trial
from coopnav.world import build_world, load_navigation_map

#: Flight time of the untimed warm-up trial before each timed one, s: long enough to reach
#: every kernel (a radio and a magnetometer step), so compilation and cache loads stay out.
WARM_UP_S = 2.0
#: Share of a trial between two progress lines on stderr.
PROGRESS_SHARE = 0.1
#: Group size of the scale measurement (issue 7: one tracked trial at N = 64).
SCALE_UAVS = 64
#: Group size of the single-trial measurements (issue 7: N = 16).
TRIAL_UAVS = 16
#: Worker counts of the Monte Carlo measurement; the speed-up is the second's over the first's.
MC_WORKERS = (1, 2)
#: The ``mode`` of :func:`trial_config` that flies the trial with the dead-reckoning estimator:
#: the simulation loop (truth, sensors, packet stores, records) without the filters.
LOOP_ONLY = "loop-only"
#: The metric compared between the Monte Carlo batches (one value per trial).
MC_METRIC = "mean_position_error_m"
#: Arguments of the start-up measurement: a 1 s demo flight that writes no time series or
#: plots, so the wall time is start-up plus a moment of flying.
STARTUP_ARGS = ("run", "--set", "scenario.duration_s=1", "--set", "output.timeseries=false",
                "--set", "output.plots=false", "--set", "output.particle_snapshots=0")


def trial_config(n_uavs: int, mode: str, duration_s: float, particles: int) -> Config:
    """The paper's baseline with group size, flight time and particles set, and no output
    files (``output.timeseries``, ``plots`` and ``particle_snapshots`` off) and no accuracy
    bound (``output.bound``, measured apart: :func:`bound`); ``mode`` is a ``filter.mode``, or
    :data:`LOOP_ONLY` for the dead-reckoning estimator."""
    estimator = ['estimator="dead-reckoning"'] if mode == LOOP_ONLY else [f'filter.mode="{mode}"']
    return resolve_config(None, "paper", [
        f"scenario.n_uavs={n_uavs}", f"scenario.duration_s={duration_s}",
        f"filter.particles={particles}", *estimator, "output.timeseries=false",
        "output.plots=false", "output.particle_snapshots=0", "output.bound=false",
    ])


def progress_lines(label: str, log: Log) -> Callable[[int, int], None]:
    """A ``run_trial`` progress callback that logs ``label: NN%`` every
    :data:`PROGRESS_SHARE` of the trial."""
    shown = [0.0]

    def progress(step: int, steps: int) -> None:
        share = step / steps if steps else 1.0
        if share >= shown[0] + PROGRESS_SHARE:
            shown[0] = share
            log(f"  {label}: {share:.0%}")

    return progress


def warmed_trial(n_uavs: int, mode: str, duration_s: float, particles: int
                 ) -> tuple[Config, MagneticMap]:
    """The config of a trial (:func:`trial_config`) and its navigation map, after an untimed
    :data:`WARM_UP_S` flight of the same kind."""
    config = trial_config(n_uavs, mode, duration_s, particles)
    navigation_map = load_navigation_map(config.map)
    run_trial(trial_config(n_uavs, mode, WARM_UP_S, particles), SEED, navigation_map)
    return config, navigation_map


def timed_trial(n_uavs: int, mode: str, settings: BenchSettings, log: Log) -> float:
    """Wall time of one trial, s, after an untimed :data:`WARM_UP_S` flight of the same kind."""
    particles = settings.trial_particles
    config, navigation_map = warmed_trial(n_uavs, mode, settings.trial_duration_s, particles)
    label = f"trial N={n_uavs} {mode}"
    log(f"  {label}: {settings.trial_duration_s:g} s flight, {particles} particles")
    start = time.perf_counter()
    run_trial(config, SEED, navigation_map, progress=progress_lines(label, log))
    wall_s = time.perf_counter() - start
    log(f"  {label}: {wall_s:.3g} s")
    return wall_s


def trials(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """One trial each: N = 16 tracked, N = 16 per-vehicle, N = 64 tracked, and N = 16 with
    the dead-reckoning estimator (``trial_loop``: the loop's cost without the filters).

    Figures: wall time (s) and real-time factor (flight s / wall s) of each, and the peak RSS
    of this process right after the per-vehicle trial (MiB).
    """
    figures: dict[str, Any] = {}
    for key, n_uavs, mode in (("trial_tracked", TRIAL_UAVS, "tracked"),
                              ("trial_per_vehicle", TRIAL_UAVS, "per-vehicle"),
                              ("trial_n64_tracked", SCALE_UAVS, "tracked"),
                              ("trial_loop", TRIAL_UAVS, LOOP_ONLY)):
        wall_s = timed_trial(n_uavs, mode, settings, log)
        figures[f"{key}_s"] = wall_s
        figures[f"{key}_real_time_factor"] = settings.trial_duration_s / wall_s
        if mode == "per-vehicle":
            figures["peak_rss_mb"] = peak_rss_mb()
    figures["trial_settings"] = {"duration_s": settings.trial_duration_s,
                                 "particles": settings.trial_particles, "preset": "paper",
                                 "uavs": TRIAL_UAVS, "n64_uavs": SCALE_UAVS, "seed": SEED}
    return figures


def bound(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The accuracy bound (:func:`coopnav.bounds.trial_bound`) of a dead-reckoning flight of
    the single trials' length at N = 16 and N = 64, after an untimed bound of a short flight
    (the compiled loops loaded).

    Figures: the bound's wall time, s (``bound_s``, ``bound_n64_s``), and flight seconds per
    wall second.
    """
    figures: dict[str, Any] = {}
    for key, n_uavs in (("bound", TRIAL_UAVS), ("bound_n64", SCALE_UAVS)):
        config = trial_config(n_uavs, LOOP_ONLY, settings.trial_duration_s, 1)
        navigation_map = load_navigation_map(config.map)
        world = build_world(config, navigation_map, stream(SEED, "map_error"))
        warm_up = trial_config(n_uavs, LOOP_ONLY, WARM_UP_S, 1)
        trial_bound(run_trial(warm_up, SEED, navigation_map), world)
        record = run_trial(config, SEED, navigation_map)
        start = time.perf_counter()
        trial_bound(record, world)
        wall_s = time.perf_counter() - start
        log(f"  bound N={n_uavs}, {settings.trial_duration_s:g} s flight: {wall_s:.3g} s")
        figures[f"{key}_s"] = wall_s
        figures[f"{key}_real_time_factor"] = settings.trial_duration_s / wall_s
    figures["bound_settings"] = {"duration_s": settings.trial_duration_s, "preset": "paper",
                                 "uavs": TRIAL_UAVS, "n64_uavs": SCALE_UAVS, "seed": SEED}
    return figures


def monte_carlo(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The same Monte Carlo batch on 1 and on 2 single-threaded workers, and in this process
    on all of numba's threads.

    One worker runs in this process with numba on one thread, as each of the 2 worker
    processes runs, so the speed-up is that of adding a worker; the third batch shows what
    numba's threads give one process instead. The workers are started and warmed by a batch
    of short flights first (as a study's session keeps them across its cases), so the
    figures are the throughput of running trials, not of starting processes. The batches on 1
    and 2 workers are flown ``mc_rounds`` times, taking turns, and each one's fastest round
    counts: a neighbour's burst on the other core slows 2 workers more than 1, and one round
    could otherwise decide the ratio. The reference:
    what two processes give on this machine
    (:func:`coopnav.bench._scaling.two_process_scaling`), 2 for two whole cores.

    Figures: trials per second of each, the speed-up of 2 workers, whether all the batches'
    per-trial metrics are identical, and the peak RSS of the largest child process (MiB).

    Raises
    ------
    RuntimeError
        A trial of a batch failed: the throughput of failed trials means nothing.
    """
    count = settings.mc_trials
    config = trial_config(settings.mc_uavs, "tracked", settings.mc_duration_s,
                          settings.mc_particles)
    warm_up = trial_config(settings.mc_uavs, "tracked", WARM_UP_S, settings.mc_particles)
    threads = numba.get_num_threads()
    rates: dict[str, float] = {}
    metrics: list[np.ndarray] = []
    batches = [("1", 1, 1), ("2", 2, 1)] * settings.mc_rounds + [("threaded", 1, threads)]
    for label, workers, numba_threads in batches:
        wall_s, metric = _timed_batch(config, warm_up, count, workers, numba_threads)
        rates[label] = max(rates.get(label, 0.0), count / wall_s)
        metrics.append(metric)
        log(f"  {count} trials on {workers} worker(s), {numba_threads} numba thread(s) each: "
            f"{wall_s:.3g} s")
    machine_scaling = two_process_scaling()
    log(f"  two processes do {machine_scaling:.3g} times the work of one here")
    identical = all(np.array_equal(metrics[0], metric, equal_nan=True) for metric in metrics)
    if not identical:
        log(f"  warning: the batches' {MC_METRIC} differ")
    return {
        "mc_trials_per_s_1": rates["1"],
        "mc_trials_per_s_2": rates["2"],
        "mc_speedup_2_workers": rates["2"] / rates["1"],
        "mc_trials_per_s_threaded": rates["threaded"],
        "machine_two_process_scaling": machine_scaling,
        "mc_metrics_identical": identical,
        "peak_rss_children_mb": peak_rss_mb(resource.RUSAGE_CHILDREN),
        "mc_settings": {"trials": count, "uavs": settings.mc_uavs,
                        "duration_s": settings.mc_duration_s,
                        "particles": settings.mc_particles, "mode": "tracked",
                        "rounds": settings.mc_rounds,
                        "workers": list(MC_WORKERS), "numba_threads": threads, "seed": SEED},
    }


def startup(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """Wall time of ``coopnav run`` in a fresh interpreter, launch to exit, of a 1 s flight.

    The last of ``startup_runs`` launches counts: the earlier ones fill numba's cache. It is an
    upper bound on the time to the first step.

    Raises
    ------
    RuntimeError
        ``coopnav run`` failed.
    """
    walls = []
    with tempfile.TemporaryDirectory(prefix="coopnav-bench-") as tmp:
        for run in range(settings.startup_runs):
            command = [sys.executable, "-c", "from coopnav.cli import app; app()",
                       *STARTUP_ARGS, "--out", str(Path(tmp) / f"run-{run}")]
            start = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True, check=False)
            walls.append(time.perf_counter() - start)
            if done.returncode != 0:
                raise RuntimeError(f"coopnav run exited with {done.returncode}: "
                                   f"{done.stderr.strip()[-2000:]}")
            log(f"  coopnav run #{run + 1}: {walls[-1]:.3g} s")
    return {
        "startup_s": walls[-1],
        "startup_first_s": walls[0],
        "startup_settings": {"runs": settings.startup_runs,
                             "command": " ".join(["coopnav", *STARTUP_ARGS])},
    }


def _timed_batch(config: Config, warm_up: Config, count: int, workers: int,
                 numba_threads: int) -> tuple[float, np.ndarray]:
    """Wall time (s) of a batch of ``count`` trials of ``config`` on ``workers`` fresh
    workers with ``numba_threads`` each, after a warm-up batch, and its per-trial
    :data:`MC_METRIC`; numba's thread count here is restored afterwards."""
    threads = numba.get_num_threads()
    numba.set_num_threads(numba_threads)
    try:
        with (tempfile.TemporaryDirectory(prefix="coopnav-bench-") as tmp,
              worker_session(Backend(workers=workers)) as backend):
            # Every worker started and warm (imports, numba's cache) before the clock.
            run_batch(warm_up, workers, Path(tmp) / "warm-up", SEED, backend)
            folder = Path(tmp) / "batch"
            start = time.perf_counter()
            run_batch(config, count, folder, SEED, backend)
            wall_s = time.perf_counter() - start
            return wall_s, _trial_metric(folder / "trials.parquet")
    finally:
        numba.set_num_threads(threads)


def _trial_metric(table_path: Path) -> np.ndarray:
    """:data:`MC_METRIC` of every trial of a batch table, in trial order.

    Raises
    ------
    RuntimeError
        A trial failed.
    """
    table = pq.read_table(table_path).sort_by("trial")
    errors = [e for e in table.column("error").to_pylist() if e is not None]
    if errors:
        raise RuntimeError(f"{len(errors)} benchmark trials failed, first: {errors[0]}")
    return np.asarray(table.column(MC_METRIC).to_numpy(zero_copy_only=False), dtype=np.float64)
