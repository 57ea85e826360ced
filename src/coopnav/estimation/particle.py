"""Cooperative magnetic localization (CML): one UAV's particle filter (docs/method.md section 4).

The model (Yang et al., 2020, section III.C) is the UAV's pose plus the rotation error
``gamma`` of the group shape the ranging EKF hands over, ``p = [x, y, theta, gamma]``, laid
out by :mod:`coopnav.estimation.state`. The algorithm is a bootstrap filter in log-weights:
propagate with the UAV's own odometry plus process noise (eq. 13), weigh by the group's
magnetic readings against the map (eq. 18, or another likelihood of
:mod:`coopnav.estimation.likelihoods`), resample with a swappable scheme
(:mod:`coopnav.estimation.resampling`) when the effective sample size drops below a threshold.
With a model of the readings' magnetic offsets (:mod:`coopnav.estimation.offsets`, docs/method.md
section 9) each particle also carries the offsets' means, Rao-Blackwellized: one covariance and
one Kalman gain for all, applied in the weights' loop. With the odometry's turn-on biases
estimated (:class:`OdometryBiases`, docs/method.md section 4) each particle carries its own
speed and yaw-rate bias, taken off its odometry as it moves. With two process-noise regimes
(``wide_noise_share > 0``, docs/method.md section 4) each particle also carries its regime,
switched as a Markov chain: the weights then choose between the one noise and a wide one that
covers an error the filter is not told of, as the readings say.
The loops run in a backend (:mod:`coopnav.estimation.backends`): compiled, or NumPy for trying
a model out; every random number is drawn here from the filter's NumPy Generator, so one seed
gives one result.

When the update carries no usable weight (every particle off the map, or the readings so far
from the map that one particle takes nearly all the weight) the filter does not stop: it
re-spreads its particles about its last estimate, records a :class:`FilterEvent` and goes on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopnav.estimation._weight_grid import weight_grid
from coopnav.estimation.backends import BACKENDS
from coopnav.estimation.likelihoods import LIKELIHOODS
from coopnav.estimation.offsets import OffsetModel, sequential_gains, time_update
from coopnav.estimation.resampling import RESAMPLERS
from coopnav.estimation.state import CML_LAYOUT, StateLayout

if TYPE_CHECKING:
    from coopnav.config import FilterConfig
    from coopnav.maps import MagneticMap

#: An update is taken for a collapse when its ESS falls below this, i.e. one particle holds
#: more than about 80 % of the weight (ESS = 1 / sum w^2): in a filter that resamples at
#: 0.5 M, one reading step can do that only when the readings contradict every particle.
COLLAPSED_ESS = 1.5
#: On divergence the position spread is inflated this much (the lost track lies outside the
#: cloud, most likely within a few times its width).
RESPREAD_FACTOR = 5.0
#: Least position sigma after a re-spread, m: the prototype's lone-UAV error, 34 m
#: (docs/method.md section 4), rounded up, so a collapsed cloud reopens to cover a typical error.
RESPREAD_MIN_M = 50.0
#: Largest position sigma after a re-spread, m: repeated events (a filter flying off the map)
#: stop growing here, where 10,000 particles still sample a 2-sigma disc about every 100 m,
#: half the default map's 200 m node spacing.
RESPREAD_MAX_M = 5000.0



#: The rows of the odometry's biases, when the filter estimates them.
BIAS_STATES = ("speed_bias", "yaw_rate_bias")
#: The row of each particle's process-noise regime (1.0: the wide noise), with two regimes.
REGIME_STATE = "wide_noise"
#: Seconds in the hour that :attr:`OdometryBiases.walk` is given over.
HOUR_S = 3600.0


class OdometryBiases(NamedTuple):
    """The odometry's turn-on biases as particle states (docs/method.md section 4).

    A UAV's odometry reads its speed and yaw rate plus a bias drawn at turn-on and white
    noise; each particle carries its own biases, drawn from their prior, and moves with its
    odometry less them. A bias is a constant, so the particles' values are only ever
    selected by resampling, never made: a small random walk keeps them apart.

    Attributes
    ----------
    sigma_v_mps, sigma_yaw_rate_rps
        Prior std of the speed (m/s) and yaw-rate (rad/s) bias.
    walk
        Each bias's random walk over an hour, as a fraction of its prior std.
    """

    sigma_v_mps: float
    sigma_yaw_rate_rps: float
    walk: float

    def walk_sigmas(self, dt_s: float) -> tuple[float, float]:
        """The random walk's sigma of each bias over ``dt_s`` seconds."""
        root = self.walk * math.sqrt(dt_s / HOUR_S)
        return root * self.sigma_v_mps, root * self.sigma_yaw_rate_rps


class _Rows(NamedTuple):
    """The rows the filter's steps read, looked up once from the layout."""

    x: int
    y: int
    heading: int
    gamma: int
    cos_gamma: int
    sin_gamma: int
    #: cos and sin of heading, then of gamma (the propagation keeps all four).
    trig: slice
    #: The magnetic offsets' means (none without offset states).
    offsets: slice
    #: The speed and yaw-rate biases (None without them).
    biases: tuple[int, int] | None
    #: The process-noise regime (None with one noise).
    wide: int | None


def _rows(layout: StateLayout, offsets: tuple[str, ...], biases: bool, regimes: bool) -> _Rows:
    row = layout.row
    trig = slice(row("cos_heading"), row("sin_gamma") + 1)
    if layout.rows[trig] != ("cos_heading", "sin_heading", "cos_gamma", "sin_gamma"):
        raise ValueError("the propagation needs heading's and gamma's cos and sin in a row")
    first = row(offsets[0]) if offsets else 0
    if layout.rows[first:first + len(offsets)] != offsets:
        raise ValueError("the weights need the offset states in a row")
    return _Rows(row("x"), row("y"), row("heading"), row("gamma"), row("cos_gamma"),
                 row("sin_gamma"), trig, slice(first, first + len(offsets)),
                 (row(BIAS_STATES[0]), row(BIAS_STATES[1])) if biases else None,
                 row(REGIME_STATE) if regimes else None)


class FilterEvent(NamedTuple):
    """Something the filter did to keep going: ``kind`` is ``"no-likelihood"`` or ``"collapse"``.

    ``"no-likelihood"``: every particle's log-likelihood was ``-inf`` or NaN (all off the map).
    ``"collapse"``: the ESS after the update fell below :data:`COLLAPSED_ESS`.
    """

    time_s: float
    kind: str


@dataclass(frozen=True)
class ParticleFilterSettings:
    """The CML filter's tuning, explicit (docs/method.md section 4;
    :class:`coopnav.config.FilterConfig`).

    Attributes
    ----------
    n_particles
        Number of particles ``M`` (paper: 10,000).
    likelihood_sigma_scale
        Likelihood sigma as a multiple of each reading's magnetometer sigma.
    process_noise_scale
        Propagation noise as a multiple of the odometry noise (the authors' code: 10).
    gamma_sigma_rad
        Random-walk sigma of ``gamma`` per :meth:`MagneticParticleFilter.predict` call, rad.
    resampling
        Name of the scheme in :data:`coopnav.estimation.resampling.RESAMPLERS`.
    resample_threshold
        Resample when ESS < ``resample_threshold * n_particles``.
    jitter_m
        Sigma of Gaussian position jitter added after each resampling, m (0: none).
    likelihood
        Name of the magnetic likelihood in
        :data:`coopnav.estimation.likelihoods.LIKELIHOODS`: ``"gaussian"`` (the paper) or
        ``"student-t"``.
    likelihood_dof
        Degrees of freedom ``nu`` of the Student-t likelihood.
    backend
        Name of the loops' backend in :data:`coopnav.estimation.backends.BACKENDS`:
        ``"numba"`` (compiled) or ``"numpy"`` (the same numbers within 1e-9, slower).
    wide_noise_share
        The share of particles that move with the wide process noise at any time (the
        stationary share of the regimes' Markov chain); 0: one noise (the paper).
    wide_noise_scale
        The wide process noise as a multiple of the odometry noise.
    wide_noise_dwell_s
        Mean time a particle stays in the wide regime, s.
    """

    n_particles: int
    likelihood_sigma_scale: float
    process_noise_scale: float
    gamma_sigma_rad: float
    resampling: str
    resample_threshold: float
    jitter_m: float
    likelihood: str = "gaussian"
    likelihood_dof: float = 4.0
    backend: str = "numba"
    wide_noise_share: float = 0.0
    wide_noise_scale: float = 10.0
    wide_noise_dwell_s: float = 300.0

    def __post_init__(self) -> None:
        if self.likelihood not in LIKELIHOODS:
            raise ValueError(f"unknown likelihood {self.likelihood!r}; choose one of "
                             f"{', '.join(LIKELIHOODS)}")
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; choose one of "
                             f"{', '.join(BACKENDS)}")
        if not self.likelihood_dof > 0:
            raise ValueError(f"likelihood_dof must be > 0, got {self.likelihood_dof}")
        if self.resampling not in RESAMPLERS:
            raise ValueError(f"unknown resampling scheme {self.resampling!r}; "
                             f"choose one of {', '.join(RESAMPLERS)}")
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        if not 0 < self.resample_threshold <= 1:
            raise ValueError(f"resample_threshold must be in (0, 1], got "
                             f"{self.resample_threshold}")
        if min(self.likelihood_sigma_scale, self.process_noise_scale) <= 0:
            raise ValueError("likelihood_sigma_scale and process_noise_scale must be > 0")
        if min(self.gamma_sigma_rad, self.jitter_m) < 0:
            raise ValueError("gamma_sigma_rad and jitter_m must be >= 0")
        if not 0 <= self.wide_noise_share < 1:
            raise ValueError(f"wide_noise_share must be in [0, 1), got {self.wide_noise_share}")
        if min(self.wide_noise_scale, self.wide_noise_dwell_s) <= 0:
            raise ValueError("wide_noise_scale and wide_noise_dwell_s must be > 0")

    @property
    def regimes(self) -> bool:
        """Whether the particles switch between two process noises."""
        return self.wide_noise_share > 0

    def switch_probabilities(self, dt_s: float) -> tuple[float, float]:
        """The probabilities that a particle switches to the wide noise and back over
        ``dt_s`` seconds: leaving at the rate ``1 / wide_noise_dwell_s``, entering so that
        ``wide_noise_share`` of the particles are wide in the chain's steady state."""
        leave = -math.expm1(-dt_s / self.wide_noise_dwell_s)
        share = self.wide_noise_share
        return min(1.0, leave * share / (1.0 - share)), leave

    @classmethod
    def from_config(cls, config: FilterConfig) -> ParticleFilterSettings:
        """The settings of a scenario's ``filter`` section."""
        return cls(
            n_particles=config.particles,
            likelihood_sigma_scale=config.likelihood_sigma_scale,
            process_noise_scale=config.process_noise_scale,
            gamma_sigma_rad=math.radians(config.gamma_sigma_deg or 0.0),
            resampling=config.resampling,
            resample_threshold=config.resample_threshold,
            jitter_m=config.jitter_m,
            likelihood=config.likelihood,
            likelihood_dof=config.likelihood_dof,
            backend=config.backend,
            wide_noise_share=config.wide_noise_share,
            wide_noise_scale=config.wide_noise_scale,
            wide_noise_dwell_s=config.wide_noise_dwell_s,
        )


class MagneticParticleFilter:
    """One UAV's CML particle filter over ``[x, y, heading, gamma]`` (or ``[x, y, heading]``).

    Parameters
    ----------
    magnetic_map
        The map the readings are matched against.
    settings
        The filter's tuning.
    initial_pose
        ``(3,)`` pose at GNSS loss: x, y (m), heading (rad).
    initial_sigma_xy_m
        Per-axis sigma of the initial position, m.
    initial_sigma_heading_rad
        Sigma of the initial heading, rad.
    rng
        The generator every draw of the filter comes from.
    with_gamma
        Estimate the group rotation ``gamma`` (False for a lone UAV, N = 1).
    initial_sigma_gamma_rad
        Sigma of the initial ``gamma``, rad (0: the group shape starts exact).
    grid_dtype
        Storage of the map grid in the likelihood kernel (float64, or float32 to halve it).
    offsets
        The model of the readings' magnetic offsets, estimated Rao-Blackwellized
        (:mod:`coopnav.estimation.offsets`); None: none (eq. 18).
    offset_prior
        The offsets' mean ``(S,)`` and covariance ``(S, S)`` at the start (a calibration's,
        :func:`coopnav.estimation.offsets.calibrate`); None: zero and the model's prior.
    odometry_biases
        The odometry's turn-on biases, estimated as particle states; None: not estimated
        (the paper).
    """

    def __init__(self, magnetic_map: MagneticMap, settings: ParticleFilterSettings,
                 initial_pose: ArrayLike, initial_sigma_xy_m: float,
                 initial_sigma_heading_rad: float, rng: np.random.Generator, *,
                 with_gamma: bool = True, initial_sigma_gamma_rad: float = 0.0,
                 grid_dtype: type[np.floating[Any]] = np.float64,
                 offsets: OffsetModel | None = None,
                 offset_prior: tuple[ArrayLike, ArrayLike] | None = None,
                 odometry_biases: OdometryBiases | None = None) -> None:
        pose = np.asarray(initial_pose, dtype=np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"initial_pose must be 3 finite numbers, got {pose!r}")
        if min(initial_sigma_xy_m, initial_sigma_heading_rad, initial_sigma_gamma_rad) < 0:
            raise ValueError("initial sigmas must be >= 0")
        self.settings = settings
        self.with_gamma = with_gamma
        self.n_states = 4 if with_gamma else 3
        self.offsets = offsets
        self.odometry_biases = odometry_biases
        names = () if offsets is None else offsets.names
        biases = () if odometry_biases is None else BIAS_STATES
        regime = (REGIME_STATE,) if settings.regimes else ()
        self._layout = StateLayout(linear=(*CML_LAYOUT.linear, *biases, *regime, *names),
                                   angles=CML_LAYOUT.angles)
        self._rows = _rows(self._layout, names, odometry_biases is not None, settings.regimes)
        self._backend = BACKENDS[settings.backend]
        likelihood = LIKELIHOODS[settings.likelihood]
        self._likelihood = likelihood
        self._likelihood_parameters = likelihood.parameters(settings.likelihood_dof)
        self._likelihood_scale = likelihood.scale(settings.likelihood_dof)
        self._state_rows = self._layout.state_rows(self.state_names)
        self.events: list[FilterEvent] = []
        self._grid_args = weight_grid(magnetic_map, grid_dtype).kernel_args()
        self._rng = rng
        self._resample = RESAMPLERS[settings.resampling]
        m = settings.n_particles
        # A filter of a handful of particles may rightly put most weight on one of them.
        self._collapse_ess = min(COLLAPSED_ESS, 0.5 * m)
        sigmas = np.array([initial_sigma_xy_m, initial_sigma_xy_m, initial_sigma_heading_rad,
                           initial_sigma_gamma_rad if with_gamma else 0.0])
        self._state = np.empty((self._layout.n_rows, m))
        draws = rng.standard_normal((4, m))
        self._state[self._layout.state_rows(CML_LAYOUT.states)] = (
            np.array([*pose, 0.0])[:, None] + sigmas[:, None] * draws)
        self._layout.fill_trig(self._state)
        if odometry_biases is not None:
            prior = np.array([odometry_biases.sigma_v_mps, odometry_biases.sigma_yaw_rate_rps])
            self._state[list(self._rows.biases or ())] = (
                prior[:, None] * rng.standard_normal((2, m)))
        if self._rows.wide is not None:
            self._state[self._rows.wide] = rng.random(m) < settings.wide_noise_share
        # A filter without bias states moves its particles by the odometry less zero, and one
        # with one noise has every particle in the one regime.
        self._zero_biases = np.zeros(m)
        self._offset_covariance, self._offset_time_s = self._start_offsets(offset_prior)
        self._offsets_out = np.empty((len(names), m))
        self._spare = np.empty_like(self._state)
        self._noise = np.empty((0, m))
        self._log_likelihood = np.empty(m)
        self._log_w = np.full(m, -math.log(m))
        self._weights = np.full(m, 1.0 / m)
        # An update's new weights go here; the old ones stay for a re-spread until it succeeds.
        self._spare_weights = np.empty(m)
        self._ess = float(m)
        # The weighted means of the state rows, from the last update until the particles
        # move (None: to be computed).
        self._means: NDArray[np.float64] | None = None

    # -- the filter steps --------------------------------------------------------------------

    def predict(self, speed_mps: ArrayLike, yaw_rate_rps: ArrayLike, dt_s: float,
                sigma_v_mps: float, sigma_yaw_rate_rps: float,
                gamma_sigma_rad: float | None = None) -> None:
        """Propagate the particles through ``K`` odometry samples (eq. 13), each particle's
        less its own odometry biases when it has them and with its regime's noise, then step
        gamma and the biases.

        Parameters
        ----------
        speed_mps, yaw_rate_rps
            ``(K,)`` measured speed (m/s) and yaw rate (rad/s) of the UAV, in time order (the
            two 10 Hz samples of a 5 Hz radio step, say).
        dt_s
            Time of one odometry sample, s.
        sigma_v_mps, sigma_yaw_rate_rps
            The odometry's noise sigmas; each particle's own speed and yaw rate get
            ``process_noise_scale`` times them (``wide_noise_scale`` times in the wide regime).
        gamma_sigma_rad
            This step's random-walk sigma of ``gamma``, rad (the cooperative estimator's,
            from the EKF's rotation uncertainty); ``None``: ``settings.gamma_sigma_rad``.
        """
        speed = np.ascontiguousarray(speed_mps, dtype=np.float64).ravel()
        yaw_rate = np.ascontiguousarray(yaw_rate_rps, dtype=np.float64).ravel()
        if speed.size != yaw_rate.size or speed.size == 0:
            raise ValueError(f"need as many speeds as yaw rates (>= 1), got {speed.size} and "
                             f"{yaw_rate.size}")
        key = np.uint64(self._rng.bit_generator.random_raw())
        self._means = None
        scale = self.settings.process_noise_scale
        state, rows = self._state, self._rows
        biases = self.odometry_biases
        bias_v = bias_w = wide = self._zero_biases
        walk_v = walk_w = 0.0
        if biases is not None and rows.biases is not None:
            bias_v, bias_w = state[rows.biases[0]], state[rows.biases[1]]
            walk_v, walk_w = biases.walk_sigmas(speed.size * float(dt_s))
        enter, leave = 0.0, 0.0
        if rows.wide is not None:
            wide = state[rows.wide]
            enter, leave = self.settings.switch_probabilities(speed.size * float(dt_s))
        self._backend.propagate(state[rows.x], state[rows.y], state[rows.heading],
                                state[rows.gamma], state[rows.trig], speed, yaw_rate,
                                float(dt_s), key, scale * sigma_v_mps,
                                scale * sigma_yaw_rate_rps,
                                self.settings.gamma_sigma_rad if gamma_sigma_rad is None
                                else gamma_sigma_rad, self.with_gamma, bias_v, bias_w,
                                walk_v, walk_w, biases is not None, wide,
                                self.settings.wide_noise_scale / scale, enter, leave,
                                rows.wide is not None)

    def update(self, rel_xy: ArrayLike, readings_nt: ArrayLike, sigma_mag_nt: ArrayLike,
               time_s: float) -> None:
        """Weigh the particles by the group's readings (eq. 18, or its Student-t form per
        ``settings.likelihood``); resample when ESS is low.

        Parameters
        ----------
        rel_xy
            ``(N, 2)`` position of every UAV relative to this one (m), ``(0, 0)`` for itself,
            from the ranging EKF (eq. 9), before the ``gamma`` correction.
        readings_nt
            ``(N,)`` magnetometer readings, nT; NaN for a UAV with none (it is left out, as is
            one whose relative position is not finite).
        sigma_mag_nt
            ``(N,)`` or scalar magnetometer sigma, nT; the likelihood uses
            ``likelihood_sigma_scale`` times it.
        time_s
            Time of the readings, s (recorded with any :class:`FilterEvent`).
        """
        rel = np.asarray(rel_xy, dtype=np.float64).reshape(-1, 2)
        readings = np.asarray(readings_nt, dtype=np.float64).ravel()
        sigma = np.asarray(sigma_mag_nt, dtype=np.float64)
        if sigma.shape != readings.shape:
            sigma = np.ascontiguousarray(np.broadcast_to(sigma, readings.shape))
        if rel.shape[0] != readings.size:
            raise ValueError(f"{rel.shape[0]} relative positions for {readings.size} readings")
        parameters, backend = self._likelihood_parameters, self._backend
        all_rel = rel
        rel, readings, factors, uavs = backend.weighing_inputs(
            rel, readings, sigma, self.settings.likelihood_sigma_scale, parameters)
        if not readings.size:
            return
        state, rows = self._state, self._rows
        states, gains, covariance = self._offset_gains(all_rel, uavs, sigma, time_s, factors)
        backend.log_likelihood(parameters, self._likelihood_scale, state[rows.x],
                               state[rows.y], state[rows.cos_gamma], state[rows.sin_gamma], rel,
                               readings, factors, state[rows.offsets], states, gains,
                               self._offsets_out, *self._grid_args, self._log_likelihood)
        # The likelihood's buffer takes the new log-weights; the old ones and the old weights
        # stay for a re-spread, which resamples by them.
        log_w = self._log_likelihood
        weights = self._spare_weights
        means = np.empty(self._layout.n_mean_rows)
        log_normalizer, ess = backend.normalize(self._log_w, log_w, weights,
                                                self._state[:self._layout.n_mean_rows], means)
        if not math.isfinite(log_normalizer):
            self._respread(time_s, "no-likelihood")
            return
        if ess < self._collapse_ess:
            self._respread(time_s, "collapse")
            return
        self._log_w, self._log_likelihood = log_w, self._log_w
        self._weights, self._spare_weights = weights, self._weights
        self._ess = ess
        self._means = means
        if self.offsets is not None:
            state[rows.offsets] = self._offsets_out
            self._offset_covariance = covariance
            # The means' offset rows are those before the readings moved them.
            self._means = None
        if ess < self.settings.resample_threshold * self.settings.n_particles:
            self._resample_by_weight()
            if self.settings.jitter_m > 0:
                self._state[:2] += self.settings.jitter_m * self._standard_normals(2)

    # -- results -----------------------------------------------------------------------------

    def estimate(self) -> NDArray[np.float64]:
        """Weighted mean state ``(n_states,)``: x, y (m), heading[, gamma] (rad).

        Angles are circular means, in (-pi, pi].
        """
        return self._layout.estimate(self._weighted_means(), self.state_names)

    def wide_noise_share(self) -> float:
        """The weight of the particles in the wide process-noise regime: how strongly the
        readings say the one noise does not cover the UAV's motion; 0 with one noise."""
        if self._rows.wide is None:
            return 0.0
        return float(self._weighted_means()[self._rows.wide])

    def odometry_bias_estimate(self) -> NDArray[np.float64]:
        """The weighted mean of the particles' speed (m/s) and yaw-rate (rad/s) biases
        ``(2,)``; empty without bias states."""
        if self._rows.biases is None:
            return np.zeros(0)
        return self._weighted_means()[list(self._rows.biases)]

    def offset_estimate(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The offsets' weighted mean ``(S,)`` and covariance ``(S, S)`` (nT; the shared
        Kalman covariance plus the spread of the particles' means), in the order of
        ``offsets.names``; empty without offset states."""
        mean = self._weighted_means()[self._rows.offsets]
        deviation = self._state[self._rows.offsets] - mean[:, None]
        spread = (deviation * self._weights) @ deviation.T
        return mean, self._offset_covariance + spread

    def covariance(self) -> NDArray[np.float64]:
        """Weighted covariance ``(n_states, n_states)`` about :meth:`estimate` (m, rad).

        Angle deviations are wrapped into (-pi, pi] before they are multiplied.
        """
        deviation = self._state[self._state_rows] - self.estimate()[:, None]
        for k, name in enumerate(self.state_names):
            if name in CML_LAYOUT.angles:
                deviation[k] = _wrap(deviation[k])
        return (deviation * self._weights) @ deviation.T

    @property
    def ess(self) -> float:
        """Effective sample size of the current weights (``M`` right after resampling)."""
        return self._ess

    @property
    def particles(self) -> NDArray[np.float64]:
        """Read-only ``(M, n_states)`` copy of the particles (columns as :meth:`estimate`).

        Headings are as propagated, not wrapped.
        """
        particles = self._state[self._state_rows].T
        particles.flags.writeable = False
        return particles

    @property
    def weights(self) -> NDArray[np.float64]:
        """Read-only ``(M,)`` normalized weights."""
        view = self._weights.view()
        view.flags.writeable = False
        return view

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state components, in order."""
        return CML_LAYOUT.states[: self.n_states]

    # -- internals ---------------------------------------------------------------------------

    def _weighted_means(self) -> NDArray[np.float64]:
        """The weighted means of the first ``n_mean_rows`` rows, kept until the particles
        move."""
        if self._means is None:
            # All rows: BLAS may sum a row otherwise in a product of fewer.
            self._means = (self._state @ self._weights)[:self._layout.n_mean_rows]
        return self._means

    def _start_offsets(self, prior: tuple[ArrayLike, ArrayLike] | None
                       ) -> tuple[NDArray[np.float64], float]:
        """Every particle's offset means and the shared covariance at the start."""
        if self.offsets is None:
            return np.zeros((0, 0)), 0.0
        size = self.offsets.n_states
        if prior is None:
            mean, covariance = np.zeros(size), self.offsets.prior()
        else:
            mean = np.asarray(prior[0], dtype=np.float64)
            covariance = np.asarray(prior[1], dtype=np.float64)
        if mean.shape != (size,) or covariance.shape != (size, size):
            raise ValueError(f"offset_prior must be ({size},) and ({size}, {size}), got "
                             f"{mean.shape} and {covariance.shape}")
        self._state[self._rows.offsets] = mean[:, None]
        return covariance, 0.0

    def _offset_gains(self, rel_xy: NDArray[np.float64], uavs: NDArray[np.int64],
                      sigma: NDArray[np.float64], time_s: float, factors: NDArray[np.float64]
                      ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """The offsets' part of an update: their time update to ``time_s`` (the particles'
        means in place, the shared covariance), then each used reading's states and gain
        (:func:`coopnav.estimation.offsets.sequential_gains`), ``factors`` set from the
        innovation variances (the likelihood's sigma is the innovation's std), and the
        covariance after the readings. Without offsets: no states, no gains."""
        model = self.offsets
        if model is None:
            return _NO_STATES[:uavs.size], _NO_GAINS[:uavs.size], self._offset_covariance
        dt = time_s - self._offset_time_s
        self._offset_time_s = time_s
        model.advance(self._state[self._rows.offsets], dt)
        prior = time_update(self._offset_covariance, model.transition(dt),
                            model.process_noise(dt, rel_xy))
        self._offset_covariance = prior
        states = model.reading_states(uavs)
        noise_var = (self.settings.likelihood_sigma_scale * sigma[uavs]) ** 2
        gains, innovation_var, covariance = sequential_gains(prior, states, noise_var)
        factors[:] = self._likelihood.factor.py_func(np.sqrt(innovation_var),
                                                     self.settings.likelihood_dof)
        return states, gains, covariance

    def _standard_normals(self, rows: int) -> NDArray[np.float64]:
        """``(rows, M)`` fresh standard normals in a reused buffer."""
        if self._noise.shape[0] < rows:
            self._noise = np.empty((rows, self.settings.n_particles))
        noise = self._noise[:rows]
        self._rng.standard_normal(out=noise)
        return noise

    def _resample_by_weight(self) -> None:
        indices = self._resample(self._weights, self._rng)
        np.take(self._state, indices, axis=1, out=self._spare)
        self._state, self._spare = self._spare, self._state
        m = self.settings.n_particles
        self._log_w.fill(-math.log(m))
        self._weights.fill(1.0 / m)
        self._ess = float(m)
        self._means = None

    def _respread(self, time_s: float, kind: str) -> None:
        """Redraw the positions about the last estimate with an inflated spread.

        The particles are first resampled by the last (pre-update) weights, so heading and
        gamma keep their distribution; the update's readings are discarded.
        """
        mean = self.estimate()
        covariance = self.covariance()
        spread = math.sqrt(0.5 * (covariance[0, 0] + covariance[1, 1]))
        sigma = min(max(RESPREAD_FACTOR * spread, RESPREAD_MIN_M), RESPREAD_MAX_M)
        self._resample_by_weight()
        self._state[:2] = mean[:2, None] + sigma * self._standard_normals(2)
        self.events.append(FilterEvent(float(time_s), kind))


#: The offsets' arguments of a filter without them: no states, no gains, for up to 1,024 UAVs.
_NO_STATES = np.zeros((1024, 0), dtype=np.int64)
_NO_GAINS = np.zeros((1024, 0))


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles wrapped into (-pi, pi]."""
    return np.asarray(-(np.mod(np.pi - angle, 2.0 * np.pi) - np.pi))
