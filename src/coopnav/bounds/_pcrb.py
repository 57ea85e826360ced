"""The posterior Cramer-Rao bound (PCRB) of a flight
(docs/method.md section 10).

The bound is that of the whole group, centralized: the smallest error covariance any
estimator that had every UAV's measurements at once could reach, along the flight's true
trajectory. The state stacks, per UAV ``i``, its pose and its odometry's turn-on biases,
``s_i = (x_i, y_i, th_i, b_v,i, b_w,i)``, then the magnetic offset states of
:class:`coopnav.estimation.offsets.OffsetModel` where the readings carry offsets. The
recursion is that of Tichavsky, Muravchik and Nehorai (1998, "Posterior Cramer-Rao bounds for
discrete-time nonlinear filtering", IEEE TSP 46(5)) for additive Gaussian noise, in its
covariance form, since two odometry noises drive three pose states and the biases are
constants (the process noise is singular)::

    P_k|k-1 = F_k P_k-1 F_k' + G_k N_i G_k'         (eq. 24, odometry)
    P_k^-1  = P_k|k-1^-1 + sum_m h_m h_m' / r_m       (eq. 25, ranges and readings)

with every Jacobian at the true state. ``F_k`` is eq. 6's, taken at the true heading, speed
and yaw rate, with the biases entering as ``-G_k`` (the odometry measures ``v + b_v + n_v``),
and ``N_i = diag(sigma_v^2, sigma_w^2)`` the sensors' true noise, not the filters' inflated
one. A range between ``i`` and ``j`` has ``h = (u, -u)`` on the two positions, ``u`` the unit
vector from ``j`` to ``i``, and ``r`` the worse radio's variance; a reading of UAV ``j`` has the
navigation map's gradient (of the map's own interpolant, :meth:`MagneticMap.gradient`) on its
position and 1 on its offset states, and ``r = sigma_mag^2``. Only the measurements actually
taken count: the schedule, the lost links, the lost UAVs and the dropouts as flown.

The update of eq. 25 is done as the Kalman filter's (``P -= P H' S^-1 H P``, ``S = H P H' +
R``), which is the same equation and needs no inverse of ``P``. Odometry couples a UAV only
to itself, so between radio steps every UAV's own 5 x 5 block is carried one odometry step at
a time (the bound between updates) and the whole matrix once per radio step with the steps'
product.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy import linalg
from threadpoolctl import threadpool_limits

from coopnav.bounds._kernels import block_congruence, carry_blocks
from coopnav.estimation.offsets import OffsetModel
from coopnav.sensors import noise_levels

if TYPE_CHECKING:
    from coopnav.config import Config
    from coopnav.maps import MagneticMap
    from coopnav.maps._map import Method
    from coopnav.simulation import TrialRecord
    from coopnav.world import World

#: States per UAV: x, y, heading, speed bias, yaw-rate bias.
UAV_STATES = 5
#: The first of them, the pose, which odometry moves; the biases are constants.
POSE_STATES = 3


@dataclass(frozen=True)
class Flight:
    """What the bound needs of a flight: the truth and which measurements were taken.

    ``truth`` ``(K+1, N, 3)`` poses (m, m, rad) at the odometry steps; ``speed_mps`` and
    ``yaw_rate_rps`` ``(K, N)`` the true motion over the step ending at ``k = 1..K``;
    ``radio_step_k`` ``(R,)`` the odometry step of each radio step; ``partner`` ``(R, N)`` each
    UAV's ranging partner (-1 when idle); ``ranged`` ``(R, N)`` whether that range was taken;
    ``read`` ``(R, N)`` whether the UAV's magnetometer reading was.
    """

    dt_s: float
    truth: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    yaw_rate_rps: NDArray[np.float64]
    radio_step_k: NDArray[np.int64]
    partner: NDArray[np.int64]
    ranged: NDArray[np.bool_]
    read: NDArray[np.bool_]

    @classmethod
    def from_record(cls, record: TrialRecord) -> Flight:
        """The flight of a trial, as flown and measured."""
        return cls(dt_s=record.dt_s, truth=record.truth, speed_mps=record.speed_true_mps,
                   yaw_rate_rps=record.yaw_rate_true_rps, radio_step_k=record.radio_step_k,
                   partner=record.partner,
                   ranged=(record.partner >= 0) & np.isfinite(record.range_m),
                   read=np.isfinite(record.magnetic_nt))

    @property
    def n_uavs(self) -> int:
        """Group size."""
        return int(self.truth.shape[1])


@dataclass(frozen=True)
class Noise:
    """The sensors' true noise, ``(N,)`` each: odometry white noise (m/s, rad/s), the std of
    the turn-on biases' prior, range (m) and magnetometer (nT) white noise; and the start's
    position std per axis (m) and heading std (rad)."""

    sigma_v_mps: NDArray[np.float64]
    sigma_yaw_rate_rps: NDArray[np.float64]
    bias_v_sigma_mps: NDArray[np.float64]
    bias_yaw_rate_sigma_rps: NDArray[np.float64]
    sigma_range_m: NDArray[np.float64]
    sigma_mag_nt: NDArray[np.float64]
    start_sigma_m: float
    start_heading_sigma_rad: float = 0.0

    @classmethod
    def from_config(cls, config: Config) -> Noise:
        """The noise of a scenario's ``sensors`` (per-UAV overrides applied) and the start's
        ``trajectory.start_sigma_m``; the UAVs know their start headings exactly."""
        levels = noise_levels(config.sensors, config.scenario.n_uavs)
        return cls(*levels, start_sigma_m=config.trajectory.start_sigma_m)


@dataclass(frozen=True)
class Bound:
    """The bound of a flight at every odometry step.

    ``position_sigma_m`` ``(K+1, N)`` is each UAV's DRMS bound ``sqrt(P_xx + P_yy)`` (m),
    ``heading_sigma_rad`` ``(K+1, N)`` its heading's; ``covariance`` the whole state's at the
    last radio step (``names`` its states).
    """

    time_s: NDArray[np.float64]
    position_sigma_m: NDArray[np.float64]
    heading_sigma_rad: NDArray[np.float64]
    covariance: NDArray[np.float64]
    names: tuple[str, ...]
    wall_time_s: float

    def mean_m(self, uav: int) -> float:
        """One UAV's bound averaged over the steps, as ``mean_position_error_m`` averages its
        error, m."""
        return float(self.position_sigma_m[:, uav].mean())

    def mean_all_m(self, present: NDArray[np.bool_]) -> float:
        """The bound averaged over the steps and the UAVs ``present`` ``(K+1, N)``, m."""
        return float(self.position_sigma_m[present].mean())


def state_names(n_uavs: int, offsets: OffsetModel | None = None) -> tuple[str, ...]:
    """The bound's states: ``x_i, y_i, heading_i, bias_v_i, bias_w_i`` per UAV, then the
    offsets'."""
    parts = ("x", "y", "heading", "bias_v", "bias_w")
    own = tuple(f"{part}_{i}" for i in range(n_uavs) for part in parts)
    return own + (offsets.names if offsets is not None else ())


def group_bound(flight: Flight, noise: Noise, navigation_map: MagneticMap,
                offsets: OffsetModel | None = None, method: Method = "bilinear") -> Bound:
    """The PCRB of ``flight`` (see the module): readings modelled as the navigation map plus
    the ``offsets`` model's states (none: plain white noise) over ``navigation_map``,
    interpolated by ``method`` as the filters do.

    BLAS and the map's compiled loops run on one thread meanwhile: the matrices (5N x 5N) are
    too small for threads to pay. Noise so large that the covariance overflows (a setting
    that validates, such as a start sigma of 1e308 m) gives a bound of inf or NaN from then
    on, not an error.
    """
    with threadpool_limits(limits=1), np.errstate(over="ignore", invalid="ignore"):
        return _recursion(flight, noise, navigation_map, offsets, method)


def _recursion(flight: Flight, noise: Noise, navigation_map: MagneticMap,
               offsets: OffsetModel | None, method: Method) -> Bound:
    started = time.perf_counter()
    n, dt = flight.n_uavs, flight.dt_s
    p = UAV_STATES * n
    size = p + (offsets.n_states if offsets is not None else 0)
    cov = np.zeros((size, size))
    blocks = _prior_blocks(noise, n)
    _set_blocks(cov, blocks)
    if offsets is not None:
        cov[p:, p:] = offsets.prior()
    steps = flight.speed_mps.shape[0]
    position_var = np.empty((steps + 1, n))
    heading_var = np.empty((steps + 1, n))
    position_var[0] = blocks[:, 0, 0] + blocks[:, 1, 1]
    heading_var[0] = blocks[:, 2, 2]
    ranges = _range_rows(flight, noise)
    readings = _reading_rows(flight, noise, _map_gradients(flight, navigation_map, method),
                             offsets)
    diagonal = _diagonal_entries(n, size)
    var_v, var_w = noise.sigma_v_mps**2, noise.sigma_yaw_rate_rps**2
    last_k = 0
    # Each radio step (epoch) at odometry step k, then the steps after the last one.
    for r, k in [*enumerate(flight.radio_step_k.tolist()), (None, steps)]:
        chain = np.broadcast_to(np.eye(UAV_STATES), (n, UAV_STATES, UAV_STATES)).copy()
        chain_noise = np.zeros((n, UAV_STATES, UAV_STATES))
        between = slice(last_k, k)
        carry_blocks(flight.truth[between, :, 2], flight.speed_mps[between],
                     flight.yaw_rate_rps[between], dt, var_v, var_w, blocks, chain,
                     chain_noise, position_var[last_k + 1:k + 1], heading_var[last_k + 1:k + 1])
        if r is None:
            break
        _propagate(cov, chain, chain_noise, diagonal)
        if offsets is not None:
            _propagate_offsets(cov, offsets, (k - last_k) * dt, flight.truth[k, :, :2], p)
        _update(cov, ranges.at(r), readings.at(r))
        blocks = _diagonal_blocks(cov, n)
        position_var[k] = blocks[:, 0, 0] + blocks[:, 1, 1]
        heading_var[k] = blocks[:, 2, 2]
        last_k = k
    return Bound(time_s=np.arange(steps + 1) * dt,
                 position_sigma_m=np.sqrt(np.maximum(position_var, 0.0)),
                 heading_sigma_rad=np.sqrt(np.maximum(heading_var, 0.0)),
                 covariance=0.5 * (cov + cov.T), names=state_names(n, offsets),
                 wall_time_s=time.perf_counter() - started)


def _prior_blocks(noise: Noise, n: int) -> NDArray[np.float64]:
    """``(N, 5, 5)`` each UAV's prior: the start's position and heading, the biases'."""
    blocks = np.zeros((n, UAV_STATES, UAV_STATES))
    blocks[:, 0, 0] = blocks[:, 1, 1] = np.float64(noise.start_sigma_m)**2
    blocks[:, 2, 2] = np.float64(noise.start_heading_sigma_rad)**2
    blocks[:, 3, 3] = noise.bias_v_sigma_mps**2
    blocks[:, 4, 4] = noise.bias_yaw_rate_sigma_rps**2
    return blocks


def _set_blocks(cov: NDArray[np.float64], blocks: NDArray[np.float64]) -> None:
    for i, block in enumerate(blocks):
        cov[UAV_STATES * i:UAV_STATES * (i + 1), UAV_STATES * i:UAV_STATES * (i + 1)] = block


def _diagonal_blocks(cov: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    p = UAV_STATES * n
    view = cov[:p, :p].reshape(n, UAV_STATES, n, UAV_STATES)
    return np.ascontiguousarray(view[np.arange(n), :, np.arange(n), :])


def _propagate(cov: NDArray[np.float64], chain: NDArray[np.float64],
               chain_noise: NDArray[np.float64], diagonal: NDArray[np.int64]) -> None:
    """``P <- F P F' + Q`` in place, ``F`` block-diagonal (the UAVs' ``chain`` of steps) on
    the UAVs' states, ``Q`` = ``chain_noise`` on their diagonal blocks, whose entries are
    ``diagonal`` in the flat ``P`` (:func:`_diagonal_entries`)."""
    block_congruence(cov, chain, POSE_STATES)
    cov.reshape(-1)[diagonal] += chain_noise.ravel()


def _diagonal_entries(n: int, size: int) -> NDArray[np.int64]:
    """The flat indices in a ``(size, size)`` matrix of the UAVs' diagonal blocks, ``(N * 25,)``
    in the order of an ``(N, 5, 5)`` array."""
    first = UAV_STATES * np.arange(n)[:, None, None]
    within = np.arange(UAV_STATES)
    return np.asarray(((first + within[None, :, None]) * size
                       + first + within[None, None, :]).ravel())


def _propagate_offsets(cov: NDArray[np.float64], offsets: OffsetModel, dt_s: float,
                       positions_m: NDArray[np.float64], p: int) -> None:
    """The offsets' time update over ``dt_s`` (their map part correlated by the UAVs' true
    distances), in place."""
    phi = offsets.transition(dt_s)
    cov[p:, :] = phi @ cov[p:, :]
    cov[:, p:] = cov[:, p:] @ phi.T
    cov[p:, p:] += offsets.process_noise(dt_s, positions_m)


def _map_gradients(flight: Flight, navigation_map: MagneticMap, method: Method
                   ) -> NDArray[np.float64]:
    """``(R, N, 2)`` the navigation map's gradient (nT/m) at every UAV's true position at
    every radio step; NaN off the map."""
    xy = flight.truth[flight.radio_step_k, :, :2]
    gx, gy = navigation_map.gradient(xy[..., 0], xy[..., 1], method=method)
    return np.stack([gx, gy], axis=-1)


@dataclass(frozen=True)
class _Rows:
    """Measurement rows of every radio step: the nonzero ``columns`` of each row of ``H`` and
    their ``values`` ``(M, c)``, the noise variances ``var`` ``(M,)``; radio step ``r``'s rows
    are ``starts[r]:starts[r + 1]``."""

    columns: NDArray[np.int64]
    values: NDArray[np.float64]
    var: NDArray[np.float64]
    starts: NDArray[np.int64]

    @classmethod
    def of(cls, steps: NDArray[np.int64], n_radio: int, columns: NDArray[np.int64],
           values: NDArray[np.float64], var: NDArray[np.float64]) -> _Rows:
        """Rows ordered by their radio step ``steps`` ``(M,)``, sorted."""
        starts = np.searchsorted(steps, np.arange(n_radio + 1))
        return cls(columns, values, var, starts)

    def at(self, r: int) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                  NDArray[np.float64]]:
        """Radio step ``r``'s ``columns``, ``values`` and ``var``."""
        rows = slice(self.starts[r], self.starts[r + 1])
        return self.columns[rows], self.values[rows], self.var[rows]


def _range_rows(flight: Flight, noise: Noise) -> _Rows:
    """A row per range taken, once per pair: ``h = (u, -u)`` on the two positions, ``u`` the
    unit vector from the partner to the lead at their true positions; the worse radio's
    variance."""
    n = flight.n_uavs
    steps, lead = np.nonzero(flight.ranged & (flight.partner > np.arange(n)))
    other = flight.partner[steps, lead]
    xy = flight.truth[flight.radio_step_k[steps], :, :2]
    rows = np.arange(steps.size)
    delta = xy[rows, lead] - xy[rows, other]
    unit = delta / np.linalg.norm(delta, axis=1, keepdims=True)
    columns = UAV_STATES * np.column_stack([lead, lead, other, other]) + np.array([0, 1, 0, 1])
    values = np.column_stack([unit, -unit])
    var = np.maximum(noise.sigma_range_m[lead], noise.sigma_range_m[other])**2
    return _Rows.of(steps, flight.radio_step_k.size, columns, values, var)


def _reading_rows(flight: Flight, noise: Noise, gradient: NDArray[np.float64],
                  offsets: OffsetModel | None) -> _Rows:
    """A row per reading taken where the map is defined: the map's gradient on the UAV's
    position, 1 on its offset states; the magnetometer's variance."""
    steps, uav = np.nonzero(flight.read & np.isfinite(gradient).all(axis=2))
    columns = [UAV_STATES * uav, UAV_STATES * uav + 1]
    values = [gradient[steps, uav, 0], gradient[steps, uav, 1]]
    if offsets is not None:
        for states in offsets.reading_states(uav).T:
            columns.append(UAV_STATES * flight.n_uavs + states)
            values.append(np.ones(uav.size))
    return _Rows.of(steps, flight.radio_step_k.size, np.column_stack(columns),
                    np.column_stack(values), noise.sigma_mag_nt[uav]**2)


def _update(cov: NDArray[np.float64], *groups: tuple[
        NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]) -> None:
    """Eq. 25 as the Kalman update ``P -= W' W``, ``W = L^-1 H P`` with ``L L' = H P H' +
    R``, in place, for the rows of ``groups`` (each ``columns``, ``values``, ``var`` of
    :class:`_Rows`). ``H`` has a few nonzeros a row, so ``P H'`` and ``H P H'`` are gathered
    from those columns rather than multiplied out."""
    cross = np.concatenate([np.einsum("smc,mc->sm", cov[:, columns], values)
                            for columns, values, _ in groups], axis=1)
    if not cross.shape[1]:
        return
    innovation = np.concatenate([np.einsum("mcb,mc->mb", cross[columns], values)
                                 for columns, values, _ in groups], axis=0)
    innovation[np.diag_indices_from(innovation)] += np.concatenate([g[2] for g in groups])
    if not np.isfinite(innovation).all():
        cov[:] = np.nan
        return
    try:
        factor = np.linalg.cholesky(innovation)
    except np.linalg.LinAlgError:
        # Not positive definite in floating point (a noise of 0, or a prior of 1e300): the
        # same update by the pseudo-inverse.
        cov -= cross @ np.linalg.pinv(innovation, hermitian=True) @ cross.T
        return
    gain_root = linalg.solve_triangular(factor, cross.T, lower=True, check_finite=False)
    cov -= gain_root.T @ gain_root


def bound_offsets(config: Config) -> OffsetModel | None:
    """The offsets the bound's readings carry: the filter's magnetometer model where
    ``filter.offsets = estimated`` (its priors are what the group knows of its sensors), and a
    map part where the truth differs from the navigation map by a known error: the truth's
    error field (``map.truth.kind = error-field``: its std and correlation length, second
    order, whose autocorrelation's curvature is the Gaussian field's), else the stated
    ``map.error_std_nt``. ``None`` where the readings are the map plus white noise."""
    truth = config.map.truth
    if truth.kind == "error-field" and truth.error_std_nt > 0:
        map_sigma, correlation, order = truth.error_std_nt, truth.error_correlation_m, 2
    else:
        map_sigma, correlation = config.map.error_std_nt, config.map.error_correlation_m
        order = {"fogm": 1, "gm2": 2}[config.filter.offset_map_model]
    estimated = config.estimator == "cooperative" and config.filter.offsets == "estimated"
    if not estimated and map_sigma == 0:
        return None
    f = config.filter
    sigmas = (f.offset_sigma_nt, f.offset_common_sigma_nt, f.offset_walk_nt,
              f.offset_common_walk_nt, f.offset_drift_ntps) if estimated else (0.0,) * 5
    return OffsetModel(n_uavs=config.scenario.n_uavs, sigma_nt=sigmas[0],
                       common_sigma_nt=sigmas[1], walk_nt=sigmas[2], common_walk_nt=sigmas[3],
                       drift_sigma_ntps=sigmas[4], map_sigma_nt=map_sigma,
                       map_correlation_m=correlation, map_order=order,
                       speed_mps=config.trajectory.speed_mean_mps)


def trial_bound(record: TrialRecord, world: World) -> Bound:
    """The bound of a flown trial, over its world's navigation map."""
    config = record.config
    return group_bound(Flight.from_record(record), Noise.from_config(config), world.navigation,
                       bound_offsets(config))
