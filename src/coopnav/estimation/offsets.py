"""The magnetic offsets: what the readings carry besides the map and white noise
(docs/method.md section 9).

A UAV's reading is ``z_j = m(p_j) + b_j + v_j``: the map at its position, an offset ``b_j`` and
white noise ``v_j ~ N(0, R_j)``. The offset is the sum of two parts, each a state of the
filter:

- the **magnetometer part** ``c_j`` (state ``bias_j``): a constant (turn-on bias, and the
  map's level error) plus a random walk. A constant plus a random walk is one random walk
  started from the constant's prior, so it is one state. The group's parts are correlated: a
  common part (the map's level, a wander every sensor shares) and each UAV's own,
  ``cov(c_i, c_j) = s_common^2 + [i = j] s_own^2`` at the start, and likewise for the walk's
  increments. One biased UAV is then told apart by the others, and the group's absolute level
  is not given away.
- the **common drift** ``d`` (state ``drift``, present when its prior std is > 0): a rate,
  nT/s, that every ``c_j`` follows, ``c_j += d dt``. A drift is a ramp, which no map feature
  mimics for long, so a rate state learns it at a small cost in the map's information, where
  a random walk loose enough to follow it would also soak up the map's slow features.
- the **map part** ``e_j`` (state ``map_j``, present when the map's error is given): the map's
  error along the UAV's track, a Gauss-Markov process of std ``s_map`` and time constant
  ``tau = L / v`` (correlation length over speed), correlated between UAVs as the error field
  is over the ground, ``corr(e_i, e_j) = exp(-d_ij^2 / (2 L^2))`` at their distance ``d_ij``:
  the UAVs close together share it. First order (``fogm``, autocorrelation
  ``exp(-|t| / tau)``), or second order (``gm2``, critically damped, with the rate
  ``map_rate_j`` as a second state: autocorrelation ``(1 + |t| / tau) exp(-|t| / tau)``, whose
  curvature at 0 is the Gaussian field's, ``1 - t^2 / (2 tau^2)``). The first order's
  spectrum falls as ``f^-2``, so it tells the filter that the error has power at short scales
  where a smooth field has none, and the filter then distrusts the map's small features, which
  carry the position; the second order's falls as ``f^-4``.

The offsets enter the readings linearly (``H`` picks ``bias_j`` and ``map_j`` for reading j,
whatever the particle), so the particle filter carries them Rao-Blackwellized (Doucet et al.,
2000, "Rao-Blackwellised particle filtering for dynamic Bayesian networks", UAI): each particle
holds their mean, all particles share one covariance ``P`` and one Kalman gain, and a
particle's weight is the Gaussian of its innovation ``z - m(p) - H b_hat`` with the innovation
variance ``H P H' + R`` (MagNav.jl's catch-all state S in one aircraft's filter; Gnadt et al.,
2022, "Signal enhancement for magnetic navigation challenge problem", arXiv:2007.12158). The
readings of one step are taken one at a time (:func:`sequential_gains`), which gives the same
joint likelihood and posterior as taking them together, and a per-particle cost of O(states)
per reading.

This module is the model (its matrices) and the shared Kalman algebra; the particle loop that
applies the gains is :func:`coopnav.estimation.kernels.log_likelihood`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
from numpy.typing import NDArray
from scipy import linalg

if TYPE_CHECKING:
    from coopnav.config import Config
    from coopnav.maps import MagneticMap


@dataclass(frozen=True)
class OffsetModel:
    """The offsets' linear-Gaussian model for a group of ``n_uavs`` (see the module).

    Attributes
    ----------
    n_uavs
        Group size: one ``bias`` state (and one ``map`` state) per UAV.
    sigma_nt, common_sigma_nt
        Prior std of each UAV's own constant and of the group's common one, nT.
    walk_nt, common_walk_nt
        Random-walk density of each UAV's own drift and of the common drift, nT/sqrt(s).
    drift_sigma_ntps
        Prior std of the common drift rate, nT/s (0: no drift state).
    map_sigma_nt
        Std of the map's error, nT (0: no map states).
    map_correlation_m
        Correlation length ``L`` of the map's error, m.
    map_order
        Order of the map part's Gauss-Markov process, 1 or 2.
    speed_mps
        The speed that turns ``L`` into the FOGM's time constant ``L / speed``, m/s.
    """

    n_uavs: int
    sigma_nt: float
    common_sigma_nt: float
    walk_nt: float
    common_walk_nt: float
    drift_sigma_ntps: float = 0.0
    map_sigma_nt: float = 0.0
    map_correlation_m: float = 2000.0
    map_order: int = 1
    speed_mps: float = 50.0

    def __post_init__(self) -> None:
        if self.n_uavs < 1:
            raise ValueError(f"n_uavs must be >= 1, got {self.n_uavs}")
        for name in ("sigma_nt", "common_sigma_nt", "walk_nt", "common_walk_nt",
                     "drift_sigma_ntps", "map_sigma_nt"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if not (self.map_correlation_m > 0 and self.speed_mps > 0):
            raise ValueError("map_correlation_m and speed_mps must be > 0")
        if self.map_order not in (1, 2):
            raise ValueError(f"map_order must be 1 or 2, got {self.map_order}")

    @classmethod
    def from_config(cls, config: Config) -> OffsetModel:
        """The model of a scenario's ``filter.offset_*`` settings and ``map.error_*``: the map
        part's std is ``filter.offset_map_fraction`` times the map's stated error."""
        f = config.filter
        return cls(n_uavs=config.scenario.n_uavs, sigma_nt=f.offset_sigma_nt,
                   common_sigma_nt=f.offset_common_sigma_nt, walk_nt=f.offset_walk_nt,
                   common_walk_nt=f.offset_common_walk_nt,
                   drift_sigma_ntps=f.offset_drift_ntps,
                   map_sigma_nt=f.offset_map_fraction * config.map.error_std_nt,
                   map_correlation_m=config.map.error_correlation_m,
                   map_order={"fogm": 1, "gm2": 2}[f.offset_map_model],
                   speed_mps=config.trajectory.speed_mean_mps)

    @property
    def with_map(self) -> bool:
        """Whether the model has the map states."""
        return self.map_sigma_nt > 0

    @property
    def with_drift(self) -> bool:
        """Whether the model has the common drift state."""
        return self.drift_sigma_ntps > 0

    @property
    def names(self) -> tuple[str, ...]:
        """The states: ``bias_0 .. bias_{N-1}``, then ``drift`` and ``map_0 .. map_{N-1}`` if
        any."""
        n = range(self.n_uavs)
        drift = ("drift",) if self.with_drift else ()
        parts = ("map", "map_rate")[:self.map_order] if self.with_map else ()
        maps = tuple(f"{part}_{j}" for part in parts for j in n)
        return (*(f"bias_{j}" for j in n), *drift, *maps)

    @property
    def _map_first(self) -> int:
        """The row of ``map_0``."""
        return self.n_uavs + int(self.with_drift)

    @property
    def map_states(self) -> slice:
        """The rows of ``map_0 .. map_{N-1}``, the map part the readings see (empty without
        map states)."""
        first = self._map_first
        return slice(first, first + self.n_uavs if self.with_map else first)

    @property
    def n_states(self) -> int:
        """Number of offset states."""
        return len(self.names)

    @property
    def tau_s(self) -> float:
        """The map part's time constant ``L / speed``, s."""
        return self.map_correlation_m / self.speed_mps

    def reading_states(self, uavs: NDArray[np.int64]) -> NDArray[np.int64]:
        """``(K, parts)``: the states whose sum is the offset of each reading, by its UAV."""
        uavs = np.asarray(uavs, dtype=np.int64)
        columns = [uavs, uavs + self._map_first] if self.with_map else [uavs]
        return np.ascontiguousarray(np.column_stack(columns))

    def prior(self) -> NDArray[np.float64]:
        """``(S, S)`` covariance at the start: the constants' and the drift's priors, the map
        part stationary."""
        n, first = self.n_uavs, self._map_first
        out = np.zeros((self.n_states, self.n_states))
        out[:n, :n] = _group_covariance(n, self.sigma_nt, self.common_sigma_nt)
        if self.with_drift:
            out[n, n] = self.drift_sigma_ntps**2
        if self.with_map:
            # The map part's correlation between UAVs is set as they fly (process_noise); at
            # the start it is taken uncorrelated, each at its stationary std.
            out[first:, first:] = np.kron(self._map_process(0.0)[2], np.eye(n))
        return out

    def transition(self, dt_s: float) -> NDArray[np.float64]:
        """``(S, S)`` the transition over ``dt_s``: 1 on the diagonal for the random walks and
        the drift, ``dt`` from the drift to every ``bias_j``, ``exp(-dt / tau)`` for the map's
        FOGM."""
        n, first = self.n_uavs, self._map_first
        out = np.eye(self.n_states)
        if self.with_drift:
            out[:n, n] = dt_s
        if self.with_map:
            out[first:, first:] = np.kron(self._map_process(dt_s)[0], np.eye(n))
        return out

    def advance(self, means: NDArray[np.float64], dt_s: float) -> None:
        """Apply :meth:`transition` to ``means`` ``(S, M)`` in place, by its structure (the
        drift added to every bias, the map part's decay), without the ``S x S`` product."""
        n, maps = self.n_uavs, self.map_states
        if self.with_drift:
            means[:n] += dt_s * means[n]
        if not self.with_map:
            return
        phi = self._map_process(dt_s)[0]
        if self.map_order == 1:
            means[maps] *= phi[0, 0]
            return
        rates = slice(maps.stop, maps.stop + n)
        level = means[maps].copy()
        means[maps] = phi[0, 0] * level + phi[0, 1] * means[rates]
        means[rates] = phi[1, 0] * level + phi[1, 1] * means[rates]

    def process_noise(self, dt_s: float, rel_xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(S, S)`` process noise over ``dt_s``, the map part's correlation from the UAVs'
        relative positions ``rel_xy`` ``(N, 2)`` (m; a UAV with no finite one is uncorrelated
        with the others). The drift is constant: no noise."""
        n, first = self.n_uavs, self._map_first
        out = np.zeros((self.n_states, self.n_states))
        out[:n, :n] = _group_covariance(n, self.walk_nt, self.common_walk_nt) * dt_s
        if self.with_map:
            out[first:, first:] = np.kron(self._map_process(dt_s)[1],
                                          self.map_correlation(rel_xy))
        return out

    @functools.lru_cache(maxsize=8)  # noqa: B019 (a frozen model: its steps repeat one dt)
    def _map_process(self, dt_s: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """One UAV's map part over ``dt_s``: transition, process noise and stationary
        covariance, ``(order, order)`` each. First order: ``phi = exp(-dt / tau)``,
        ``q = (1 - phi^2) s^2``. Second order: ``x = [e, e']``, ``x' = A x + [0, w]`` with
        ``A = [[0, 1], [-b^2, -2 b]]``, ``b = 1 / tau`` and ``w`` white of density
        ``4 b^3 s^2`` (stationary ``diag(s^2, b^2 s^2)``), discretized exactly by Van Loan's
        method (Van Loan, 1978, "Computing integrals involving the matrix exponential", IEEE
        TAC 23(3)). Cached: a filter's updates share one ``dt`` and read the block three
        times each (transition, noise, the means' advance); the arrays are read, not written."""
        var = self.map_sigma_nt**2
        if self.map_order == 1:
            phi = math.exp(-dt_s / self.tau_s)
            return np.array([[phi]]), np.array([[(1.0 - phi * phi) * var]]), np.array([[var]])
        b = 1.0 / self.tau_s
        a = np.array([[0.0, 1.0], [-b * b, -2.0 * b]])
        noise = np.array([[0.0, 0.0], [0.0, 4.0 * b**3 * var]])
        block = np.zeros((4, 4))
        block[:2, :2] = -a
        block[:2, 2:] = noise
        block[2:, 2:] = a.T
        exp = linalg.expm(block * dt_s)
        phi = exp[2:, 2:].T
        q = phi @ exp[:2, 2:]
        return phi, 0.5 * (q + q.T), np.diag([var, b * b * var])

    def map_correlation(self, rel_xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(N, N)``: ``exp(-d_ij^2 / (2 L^2))`` of the UAVs' distances (the identity's row
        and column for a UAV whose position is not finite)."""
        rel = np.asarray(rel_xy, dtype=np.float64).reshape(self.n_uavs, 2)
        known = np.asarray(np.isfinite(rel).all(axis=1))
        delta = rel[:, None, :] - rel[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", delta, delta)
        corr = np.exp(-0.5 * d2 / self.map_correlation_m**2)
        corr[~(known[:, None] & known[None, :])] = 0.0
        np.fill_diagonal(corr, 1.0)
        return corr


def _group_covariance(n: int, own: float, common: float) -> NDArray[np.float64]:
    """``common^2 1 1' + own^2 I``, ``(n, n)``."""
    return np.full((n, n), common * common) + own * own * np.eye(n)


def time_update(covariance: NDArray[np.float64], phi: NDArray[np.float64],
                noise: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Phi P Phi' + Q``."""
    return np.asarray(phi @ covariance @ phi.T + noise)


def sequential_gains(covariance: NDArray[np.float64], states: NDArray[np.int64],
                     noise_var: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The shared Kalman part of one step's readings, taken one at a time.

    Reading k's offset is the sum of the states ``states[k]`` (``h_k``, a row of ones there).
    With ``P_0 = covariance``, for k = 1..K: ``s_k = h_k P_{k-1} h_k' + R_k``,
    ``g_k = P_{k-1} h_k' / s_k``, ``P_k = P_{k-1} - g_k s_k g_k'``. A particle's mean then
    takes ``b += g_k e_k`` with its innovation ``e_k`` of reading k after the earlier ones,
    and its log-weight ``-e_k^2 / (2 s_k)`` (the same for every particle but for ``e_k``).
    Compiled: it runs at every update.

    Parameters
    ----------
    covariance
        ``(S, S)`` the offsets' covariance before the readings.
    states
        ``(K, parts)`` each reading's states (:meth:`OffsetModel.reading_states`).
    noise_var
        ``(K,)`` each reading's white-noise variance ``R_k``, nT^2.

    Returns
    -------
    gains, innovation_var, covariance
        ``(K, S)`` the gains, ``(K,)`` the innovation variances ``s_k``, and ``P_K``.
    """
    p = np.array(covariance, dtype=np.float64)
    gains = np.empty((states.shape[0], p.shape[0]))
    innovation_var = np.empty(states.shape[0])
    _sequential_gains(p, np.ascontiguousarray(states, dtype=np.int64),
                      np.ascontiguousarray(noise_var, dtype=np.float64), gains, innovation_var)
    return gains, innovation_var, p


@numba.njit(cache=True)
def _sequential_gains(p, states, noise_var, gains, innovation_var):
    """:func:`sequential_gains` in place: ``p`` becomes ``P_K``."""
    size = p.shape[0]
    ph = np.empty(size)
    for k in range(states.shape[0]):
        for a in range(size):
            total = 0.0
            for part in range(states.shape[1]):
                total += p[a, states[k, part]]
            ph[a] = total
        s = noise_var[k]
        for part in range(states.shape[1]):
            s += ph[states[k, part]]
        innovation_var[k] = s
        for a in range(size):
            gains[k, a] = ph[a] / s
        for a in range(size):
            for b in range(a, size):
                # P -= g s g' = ph ph' / s, kept symmetric to the last bit.
                value = p[a, b] - gains[k, a] * ph[b]
                p[a, b] = value
                p[b, a] = value


@dataclass(frozen=True)
class Calibration:
    """Magnetometer readings taken while GNSS still gave the positions (``scenario.calibration_s``).

    Attributes
    ----------
    time_s
        ``(C,)`` times of the readings, s from GNSS loss (negative).
    positions_m
        ``(C, N, 2)`` the GNSS positions of every UAV at each reading, m.
    readings_nt
        ``(C, N)`` the readings, nT (NaN: none).
    """

    time_s: NDArray[np.float64]
    positions_m: NDArray[np.float64]
    readings_nt: NDArray[np.float64]


def calibrate(model: OffsetModel, navigation_map: MagneticMap, calibration: Calibration,
              sigma_nt: NDArray[np.float64]
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The offsets' mean and covariance at GNSS loss, learnt from a calibration: a Kalman filter
    of the offsets alone on ``z_j - m(p_j)`` at the known positions (``sigma_nt`` ``(N,)``: the
    readings' white-noise sigmas). Starts from :meth:`OffsetModel.prior`; ends at time 0."""
    mean = np.zeros(model.n_states)
    covariance = model.prior()
    uavs = np.arange(model.n_uavs)
    last = float(calibration.time_s[0]) if calibration.time_s.size else 0.0
    for t, xy, z in zip(calibration.time_s, calibration.positions_m, calibration.readings_nt,
                        strict=True):
        mean, covariance = _predict(model, mean, covariance, float(t) - last, xy - xy[0])
        last = float(t)
        residual = z - navigation_map.interpolate(xy[:, 0], xy[:, 1])
        used = np.isfinite(residual) & (sigma_nt > 0)
        if not used.any():
            continue
        states = model.reading_states(uavs[used])
        gains, _, covariance = sequential_gains(covariance, states, sigma_nt[used] ** 2)
        for k, e in enumerate(residual[used]):
            mean = mean + gains[k] * (e - mean[states[k]].sum())
    return _predict(model, mean, covariance, -last, (calibration.positions_m[-1]
                    - calibration.positions_m[-1][0]) if calibration.time_s.size
                    else np.zeros((model.n_uavs, 2)))


def _predict(model: OffsetModel, mean: NDArray[np.float64], covariance: NDArray[np.float64],
             dt_s: float, rel_xy: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if dt_s <= 0:
        return mean, covariance
    phi = model.transition(dt_s)
    return phi @ mean, time_update(covariance, phi, model.process_noise(dt_s, rel_xy))


def no_offsets(n_particles: int, n_readings: int
               ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64],
                          NDArray[np.float64]]:
    """The offset arguments of :func:`coopnav.estimation.kernels.log_likelihood` for a filter
    without offset states: ``(0, M)`` means in and out, ``(K, 0)`` states and gains."""
    return (np.zeros((0, n_particles)), np.zeros((n_readings, 0), dtype=np.int64),
            np.zeros((n_readings, 0)), np.zeros((0, n_particles)))
