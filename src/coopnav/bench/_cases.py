"""The in-process measurements: weight kernel, map interpolation, filter step (and its cost
with the magnetic offsets estimated), EKF step.

Each function is one measurement and holds the only call of the code it measures, so a change
of a kernel's signature is fixed in one place. Each returns its figures (flat keys, as the
JSON holds them) and the settings they were measured with.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from threadpoolctl import threadpool_limits

from coopnav.bench._flights import SCALE_UAVS, TRIAL_UAVS
from coopnav.bench._gather import gather_sum, node_indices
from coopnav.bench._scene import (
    CLOUD_SIGMA_XY_M,
    PAPER,
    SEED,
    GroupScene,
    odometry_samples,
    odometry_sigmas,
    radio_step_s,
)
from coopnav.bench._settings import BenchSettings, Log
from coopnav.bench._timing import best_of, best_of_one_thread, mean_step_time, mean_step_times
from coopnav.config import resolve_config
from coopnav.estimation import (
    MagneticParticleFilter,
    ParticleFilterSettings,
    RangingEKF,
    kernels,
    reference,
)
from coopnav.estimation._weight_grid import WeightGrid, weight_grid
from coopnav.estimation.likelihoods import LIKELIHOODS
from coopnav.estimation.offsets import OffsetModel, no_offsets
from coopnav.maps import KernelGrid
from coopnav.maps._interp import BILINEAR, interpolate_points

#: The likelihood the weight kernel is measured with (the paper's).
GAUSSIAN = LIKELIHOODS["gaussian"]
#: Per-axis spread of the interpolation points about each UAV, m (a few filter clouds wide).
INTERP_SIGMA_M = 300.0
#: Initial heading spread of the measured filter, rad (about half a degree).
INITIAL_SIGMA_HEADING_RAD = 0.01
#: The propagation kernel's gamma random walk per step (the authors' 0.001 deg).
BENCH_GAMMA_SIGMA_RAD = math.radians(0.001)
#: Group size of the offsets measurement (the paper's baseline, as in the faults study).
OFFSETS_UAVS = 8
#: The map's stated error of the offsets measurement's filter with map states, nT (the faults
#: study's realistic case).
OFFSETS_MAP_ERROR_NT = 10.0


def weight_kernel(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The particle filter's weight kernel against its NumPy reference, on the same cloud.

    ``M`` particles about UAV 0 of a group of ``N`` on the default map, readings of the true
    positions with the paper's noise. Figures: likelihood terms (particle-UAV pairs) per
    second of the kernel (all threads, one thread, float32 grid) and of the reference, the
    speed-up, and the largest difference of the two results (a record: tests/test_bench.py
    checks that they agree); and the rate of the kernel's map reads alone
    (:mod:`coopnav.bench._gather`, the same nodes) and the kernel's rate as a share of it.
    """
    m, n = settings.kernel_particles, settings.kernel_uavs
    scene = GroupScene.on_default_map(n)
    inputs = WeightInputs.about_uav_0(scene, m, np.random.default_rng(SEED))
    out = np.empty(m)

    def compiled(grid: WeightGrid) -> Callable[[], None]:
        return inputs.weigh(grid, out)

    map_grid = scene.magnetic_map.kernel_grid(np.float64)
    grid64 = weight_grid(scene.magnetic_map, np.float64)

    def numpy_reference() -> NDArray[np.float64]:
        return inputs.numpy_reference(grid64)

    grid32 = weight_grid(scene.magnetic_map, np.float32)
    repeats, budget = settings.kernel_repeats, settings.kernel_budget_s
    kernel_s = best_of(compiled(grid64), repeats, budget)
    expected = numpy_reference()
    difference = _max_abs_difference(out, expected)
    numpy_s = best_of(numpy_reference, repeats, budget)
    log(f"  kernel {m * n / kernel_s:.3g} updates/s, NumPy {m * n / numpy_s:.3g}")
    one_thread_s = best_of_one_thread(compiled(grid64), repeats, budget)
    row = map_grid.values.shape[1]
    nodes = node_indices(inputs.px, inputs.py, inputs.rel_xy, map_grid.x0_m, map_grid.y0_m,
                         map_grid.inv_dx, map_grid.inv_dy, row)
    flat = map_grid.values.ravel()
    gather_s = best_of(lambda: gather_sum(flat, nodes, row, out), repeats, budget)
    float32_s = best_of(compiled(grid32), repeats, budget)
    float32_difference = _max_abs_difference(out, expected)  # out: the float32 grid's now
    return {
        "kernel_updates_per_s": m * n / kernel_s,
        "numpy_updates_per_s": m * n / numpy_s,
        "kernel_speedup": numpy_s / kernel_s,
        "kernel_max_abs_difference": difference,
        "kernel_1thread_updates_per_s": m * n / one_thread_s,
        "gather_terms_per_s": m * n / gather_s,
        "kernel_gather_share": gather_s / kernel_s,
        "kernel_float32_updates_per_s": m * n / float32_s,
        "kernel_float32_max_abs_difference": float32_difference,
        "kernel_settings": {"particles": m, "uavs": n, "repeats": repeats, "budget_s": budget,
                            "cloud_sigma_xy_m": CLOUD_SIGMA_XY_M},
    }


def map_interpolation(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """Bilinear interpolation of the default map: the numba kernel against
    :func:`scipy.ndimage.map_coordinates` on the same points (clusters about a group's UAVs).

    Figures: points per second (all threads, one thread, float32 grid; scipy on the float64
    grid), the speed-up and the largest difference from scipy, nT (a record:
    tests/test_bench.py checks that they agree).
    """
    scene = GroupScene.on_default_map(settings.kernel_uavs)
    count = settings.interp_points
    xs, ys = interpolation_points(scene, count, np.random.default_rng(SEED))
    out = np.empty(count)

    def compiled(grid: KernelGrid) -> Callable[[], None]:
        return lambda: interpolate_points(grid.values, grid.x0_m, grid.y0_m, grid.inv_dx,
                                          grid.inv_dy, xs, ys, BILINEAR, False, out)

    grid64 = scene.magnetic_map.kernel_grid(np.float64)

    def scipy_reference() -> NDArray[np.float64]:
        return scipy_bilinear(grid64, xs, ys)

    repeats, budget = settings.kernel_repeats, settings.kernel_budget_s
    kernel_s = best_of(compiled(grid64), repeats, budget)
    difference = _max_abs_difference(out, scipy_reference())
    scipy_s = best_of(scipy_reference, repeats, budget)
    log(f"  interpolation {count / kernel_s:.3g} points/s, scipy {count / scipy_s:.3g}")
    return {
        "interp_points_per_s": count / kernel_s,
        "scipy_points_per_s": count / scipy_s,
        "interp_speedup": scipy_s / kernel_s,
        "interp_max_abs_difference_nt": difference,
        "interp_1thread_points_per_s": count / best_of_one_thread(compiled(grid64), repeats,
                                                                  budget),
        "interp_float32_points_per_s": count / best_of(
            compiled(scene.magnetic_map.kernel_grid(np.float32)), repeats, budget),
        "interp_settings": {"points": count, "repeats": repeats, "budget_s": budget,
                            "sigma_m": INTERP_SIGMA_M},
    }


def interpolation_points(scene: GroupScene, count: int, rng: np.random.Generator
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``count`` points ``(x, y)`` in clusters of :data:`INTERP_SIGMA_M` about the UAVs of
    ``scene``, m."""
    which = rng.integers(0, scene.n_uavs, count)
    centres = scene.origin_xy_m + scene.rel_xy_m[which]
    return (centres[:, 0] + INTERP_SIGMA_M * rng.standard_normal(count),
            centres[:, 1] + INTERP_SIGMA_M * rng.standard_normal(count))


def scipy_bilinear(grid: KernelGrid, xs: NDArray[np.float64], ys: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """Bilinear interpolation of ``grid`` at ``(xs, ys)`` by
    :func:`scipy.ndimage.map_coordinates`, nT: the reference of the numba kernel."""
    index = np.vstack([(ys - grid.y0_m) * grid.inv_dy, (xs - grid.x0_m) * grid.inv_dx])
    return np.asarray(ndimage.map_coordinates(grid.values, index, order=1, mode="nearest"))


def filter_step(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """One CML particle filter step (predict, weigh, normalize, ESS, resample when due).

    UAV 0's filter follows its group east at the paper's mean speed (:func:`cml_steps`).
    Figure: mean milliseconds per step.
    """
    scene = GroupScene.on_default_map(settings.kernel_uavs)
    steps = settings.filter_steps
    filter_settings, (step,) = cml_steps(scene, settings.filter_particles, steps, [None])
    step_s = mean_step_time(step, steps)
    log(f"  filter step {1e3 * step_s:.3g} ms")
    return {
        "filter_step_ms": 1e3 * step_s,
        "filter_settings": {"particles": settings.filter_particles, "uavs": scene.n_uavs,
                            "steps": steps, "resampling": filter_settings.resampling},
    }


def offsets_step(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The CML filter step with the magnetic offsets estimated against the same step without.

    Three filters of UAV 0 in a group of :data:`OFFSETS_UAVS` follow it east on the same
    readings (:func:`cml_steps`), taking turns step by step (:func:`mean_step_times`): no
    offsets, the offsets' magnetometer states (one per UAV), and those plus the map's error
    states (:data:`OFFSETS_MAP_ERROR_NT`). Figures: mean milliseconds per step of each, and
    each step with offsets over the step without. BLAS runs on one thread, as in a trial
    (:func:`coopnav.simulation.run_trial`): the offsets' small products then cost what they
    do there, not the wake-up of BLAS threads that compete with numba's.
    """
    scene = GroupScene.on_default_map(OFFSETS_UAVS)
    steps = settings.offsets_steps
    models = [None, offset_model(OFFSETS_UAVS, 0.0),
              offset_model(OFFSETS_UAVS, OFFSETS_MAP_ERROR_NT)]
    filter_settings, steppers = cml_steps(scene, settings.filter_particles, steps, models)
    with threadpool_limits(limits=1, user_api="blas"):
        plain_s, offsets_s, map_s = mean_step_times(steppers, steps)
    log(f"  filter step at N = {OFFSETS_UAVS} {1e3 * plain_s:.3g} ms, with offsets "
        f"{1e3 * offsets_s:.3g} ms, with map states too {1e3 * map_s:.3g} ms")
    return {
        "filter_n8_step_ms": 1e3 * plain_s,
        "filter_offsets_step_ms": 1e3 * offsets_s,
        "filter_offsets_map_step_ms": 1e3 * map_s,
        "filter_offsets_step_ratio": offsets_s / plain_s,
        "filter_offsets_map_step_ratio": map_s / plain_s,
        "offsets_settings": {"particles": settings.filter_particles, "uavs": scene.n_uavs,
                             "steps": steps, "resampling": filter_settings.resampling,
                             "states": [0 if model is None else model.n_states
                                        for model in models],
                             "map_error_nt": OFFSETS_MAP_ERROR_NT},
    }


def offset_model(n_uavs: int, map_error_nt: float) -> OffsetModel:
    """The offsets' model of the ``paper`` preset for a group of ``n_uavs`` with
    ``filter.offsets = estimated`` and the map's stated error ``map_error_nt`` (0: no map
    states)."""
    config = resolve_config(None, "paper", [f"scenario.n_uavs={n_uavs}",
                                            "filter.offsets=estimated",
                                            f"map.error_std_nt={map_error_nt!r}"])
    return OffsetModel.from_config(config)


def cml_steps(scene: GroupScene, particles: int, steps: int,
              offsets: Sequence[OffsetModel | None]
              ) -> tuple[ParticleFilterSettings, list[Callable[[int], None]]]:
    """The paper's filter settings at ``particles``, and a step function per offsets model
    (None: no offsets) of a CML filter of UAV 0 of ``scene``.

    Every filter starts from the same cloud and follows the group east at the paper's mean
    speed; its step ``k`` (0 to ``steps``) is a predict through the radio step's odometry
    samples and an update by the group's readings there, the same readings for every filter.
    """
    rng = np.random.default_rng(SEED)
    dt, samples = odometry_samples()
    speed = np.full(samples, PAPER.trajectory.speed_mean_mps)
    yaw_rate = np.zeros(samples)
    sigma_v, sigma_yaw_rate = odometry_sigmas()
    step_east_m = radio_step_s() * PAPER.trajectory.speed_mean_mps
    readings = [scene.readings(rng, (k + 1) * step_east_m) for k in range(steps + 1)]
    filter_settings = dataclasses.replace(ParticleFilterSettings.from_config(PAPER.filter),
                                          n_particles=particles)
    sigma_mag = PAPER.sensors.sigma_mag_nt

    def stepper(model: OffsetModel | None) -> Callable[[int], None]:
        cml = MagneticParticleFilter(scene.magnetic_map, filter_settings,
                                     [*scene.origin_xy_m, 0.0], CLOUD_SIGMA_XY_M,
                                     INITIAL_SIGMA_HEADING_RAD, np.random.default_rng(SEED),
                                     with_gamma=True, offsets=model)

        def step(k: int) -> None:
            cml.predict(speed, yaw_rate, dt, sigma_v, sigma_yaw_rate)
            cml.update(scene.rel_xy_m, readings[k], sigma_mag, (k + 1) * radio_step_s())

        return step

    return filter_settings, [stepper(model) for model in offsets]


def ekf_step(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """One CRL EKF step for the group as the cooperative estimator takes it: a predict and a
    range update of one matching, in one call (:meth:`RangingEKF.predict_and_update`).

    The two matchings ``(2i, 2i+1)`` and ``(2i+1, 2i+2 mod N)`` alternate. Figure: mean
    milliseconds per step.
    """
    n = settings.ekf_uavs
    scene = GroupScene.on_default_map(n)
    rng = np.random.default_rng(SEED)
    poses = np.column_stack([scene.origin_xy_m + scene.rel_xy_m, np.zeros(n)])
    sigma_v, sigma_yaw_rate = odometry_sigmas()
    crl = RangingEKF(poses, sigma_v, sigma_yaw_rate)
    even = np.arange(n - n % 2)
    matchings = [even.reshape(-1, 2), ((even + 1) % n).reshape(-1, 2)]
    xy = poses[:, :2]
    sigma_range = PAPER.sensors.sigma_range_m
    # The group flies in formation, so the true ranges stay those of the start.
    distances = [np.hypot(*(xy[pairs[:, 0]] - xy[pairs[:, 1]]).T) for pairs in matchings]
    ranges = [distances[k % 2] + sigma_range * rng.standard_normal(len(matchings[k % 2]))
              for k in range(settings.ekf_steps + 1)]
    speed = np.full(n, PAPER.trajectory.speed_mean_mps)
    yaw_rate = np.zeros(n)

    def step(k: int) -> None:
        crl.predict_and_update(speed, yaw_rate, radio_step_s(), None, matchings[k % 2],
                               ranges[k], sigma_range)

    step_s = mean_step_time(step, settings.ekf_steps)
    log(f"  EKF step {1e3 * step_s:.3g} ms")
    return {
        "ekf_step_ms": 1e3 * step_s,
        "ekf_settings": {"uavs": n, "pairs": len(matchings[0]), "steps": settings.ekf_steps},
    }


def kernel_floor(settings: BenchSettings, log: Log) -> dict[str, Any]:
    """The kernels' time in a trial of the trial measurements' size: what no trial can beat,
    whatever the rest of its loop costs.

    One filter step's kernels on the trial's particles about UAV 0: the propagation through
    the radio step's odometry samples and the weighing by the readings of N = 16 and of
    N = 64 UAVs, each the best of ``kernel_repeats`` calls or more (``kernel_budget_s``).
    Figures: each in ms, and their sum times the flight's radio steps (and times 16 filters
    for per-vehicle), in s.
    """
    m, repeats = settings.trial_particles, settings.kernel_repeats
    budget = settings.kernel_budget_s
    rng = np.random.default_rng(SEED)
    dt, samples = odometry_samples()
    speed = np.full(samples, PAPER.trajectory.speed_mean_mps)
    yaw_rate = np.zeros(samples)
    sigma_v, sigma_yaw_rate = odometry_sigmas()
    scene = GroupScene.on_default_map(TRIAL_UAVS)
    px, py, pgamma = scene.cloud(rng, m)
    heading = np.zeros(m)
    trig = np.vstack([np.ones(m), np.zeros(m), np.cos(pgamma), np.sin(pgamma)])
    key = np.uint64(SEED)
    no_biases = np.zeros(m)
    propagate_s = best_of(lambda: kernels.propagate(
        px.copy(), py.copy(), heading.copy(), pgamma.copy(), trig.copy(), speed, yaw_rate, dt,
        key, sigma_v, sigma_yaw_rate, BENCH_GAMMA_SIGMA_RAD, True, no_biases, no_biases, 0.0,
        0.0, False, no_biases, 1.0, 0.0, 0.0, False),
        repeats, budget)
    weigh_s = {n: _weigh_time(n, m, rng, repeats, budget) for n in (TRIAL_UAVS, SCALE_UAVS)}
    steps = round(settings.trial_duration_s / radio_step_s())
    tracked_s = steps * (propagate_s + weigh_s[TRIAL_UAVS])
    log(f"  kernels per filter step: propagate {1e3 * propagate_s:.3g} ms, weigh "
        f"{1e3 * weigh_s[TRIAL_UAVS]:.3g} ms (N = {SCALE_UAVS}: {1e3 * weigh_s[SCALE_UAVS]:.3g})")
    return {
        "floor_propagate_ms": 1e3 * propagate_s,
        "floor_weigh_ms": 1e3 * weigh_s[TRIAL_UAVS],
        "floor_weigh_n64_ms": 1e3 * weigh_s[SCALE_UAVS],
        "floor_trial_tracked_s": tracked_s,
        "floor_trial_per_vehicle_s": TRIAL_UAVS * tracked_s,
        "floor_trial_n64_tracked_s": steps * (propagate_s + weigh_s[SCALE_UAVS]),
        "floor_settings": {"particles": m, "odometry_samples": samples, "filter_steps": steps,
                           "repeats": repeats, "budget_s": budget},
    }


def _weigh_time(n: int, m: int, rng: np.random.Generator, repeats: int, budget_s: float
                ) -> float:
    """Best time (s) of the weight kernel for ``m`` particles about UAV 0 of a group of ``n``
    on the default map."""
    scene = GroupScene.on_default_map(n)
    inputs = WeightInputs.about_uav_0(scene, m, rng)
    return best_of(inputs.weigh(weight_grid(scene.magnetic_map), np.empty(m)), repeats,
                   budget_s)


class WeightInputs(NamedTuple):
    """The weight kernel's arguments before the map grid, in its order."""

    px: NDArray[np.float64]
    py: NDArray[np.float64]
    cos_gamma: NDArray[np.float64]
    sin_gamma: NDArray[np.float64]
    rel_xy: NDArray[np.float64]
    readings: NDArray[np.float64]
    inv_two_sigma2: NDArray[np.float64]

    @classmethod
    def about_uav_0(cls, scene: GroupScene, m: int, rng: np.random.Generator) -> WeightInputs:
        """``m`` particles about UAV 0 of ``scene`` and the group's readings with the paper's
        noise; the filter keeps each particle's cos and sin of gamma, and so do these."""
        px, py, gamma = scene.cloud(rng, m)
        readings = scene.readings(rng)
        return cls(px, py, np.cos(gamma), np.sin(gamma), np.ascontiguousarray(scene.rel_xy_m),
                   readings, np.full(scene.n_uavs, 0.5 / PAPER.sensors.sigma_mag_nt**2))

    def weigh(self, grid: WeightGrid, out: NDArray[np.float64]) -> Callable[[], None]:
        """A call of the weight kernel on these inputs and ``grid``, into ``out``."""
        args = (*no_offsets(self.px.size, self.readings.size), *grid.kernel_args())
        return lambda: kernels.log_likelihood(GAUSSIAN.parameters(), 1.0, *self, *args, out)

    def numpy_reference(self, grid: WeightGrid) -> NDArray[np.float64]:
        """The weight kernel's result on these inputs and ``grid`` from its NumPy reference."""
        expected = np.empty(self.px.size)
        args = (*no_offsets(self.px.size, self.readings.size), *grid.kernel_args())
        reference.log_likelihood(GAUSSIAN.parameters(), 1.0, *self, *args,  # type: ignore[arg-type]
                                 expected)
        return expected


def _max_abs_difference(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Largest ``|a - b|`` where both are finite (0 when none is)."""
    finite = np.isfinite(a) & np.isfinite(b)
    return float(np.max(np.abs(a[finite] - b[finite]), initial=0.0))
