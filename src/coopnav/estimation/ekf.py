"""Cooperative ranging localization (CRL): one EKF over every UAV's pose (paper section III.B).

The state stacks the poses, ``x = [x1 y1 th1 ... xN yN thN]`` (m, m, rad), with covariance
``P`` (3N, 3N). Prediction is the paper's motion model (eq. 6;
:mod:`coopnav.estimation.motion`) with the odometry noise mapped through its Jacobian; the
update uses the ranges of one radio step's matching, ``h_ij = ||p_i - p_j||`` (eq. 7). Ranges
carry no absolute information: they fix the group's shape, not where the group is nor how it
is turned (the rotation gamma is left to CML, section III.C).

A UAV taken for lost is dropped from the filter (:meth:`RangingEKF.drop`): its rows and
columns leave the state, which marginalizes it out exactly, and the group shrinks. The state
holds the UAVs of :attr:`RangingEKF.members` in order; every argument and result is by UAV of
the original group, with NaN for the UAVs dropped.

The equations are the standard EKF the paper cites (Simon, Optimal State Estimation, 2006).
The covariance update is the Joseph form (ibid., chapter 5),
``(I - K H) P (I - K H)^T + K R K^T``, multiplied out: ``P + L K^T + K L^T`` with
``L = K S / 2 - P H^T``, ``S = H P H^T + R``. The two are equal for any gain ``K``, so the
update keeps the Joseph form's first-order insensitivity to errors in ``K``; and it is exactly
symmetric. In floating point neither form keeps ``P`` positive definite once its smallest
eigenvalue nears ``1e-16 ||P||``: with the paper's odometry noise, range sigmas below about
3e-7 m, where the product form, tried, came out indefinite as often. From the paper's range
noise down to 1e-6 m, ``P`` stays positive definite (tests/estimation/test_ekf.py).
"""

from __future__ import annotations

import copy

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import chdtri

from coopnav.estimation import _ekf_kernels, _error_covariance, motion
from coopnav.vehicles import wrap_angle

#: Initial position uncertainty per axis: every pose is known to about 1 m at GNSS loss
#: (paper section IV; docs/method.md section 1).
INITIAL_SIGMA_XY_M = 1.0
#: Initial heading uncertainty, 0.1 deg: the default of ``FilterConfig.initial_sigma_heading_deg``.
INITIAL_SIGMA_HEADING_RAD = float(np.deg2rad(0.1))
#: Below this predicted distance the range Jacobian ``(p_i - p_j) / ||p_i - p_j||`` is
#: undefined in practice; far below any separation a 1 m range noise could resolve.
MIN_PREDICTED_RANGE_M = 1e-3
#: Below this yaw-rate sigma the authors' code inflates it tenfold in Q (init_ekf.m).
AUTHORS_YAW_INFLATION_BELOW_RPS = np.deg2rad(0.5)
#: ``state_noise`` for the kernel when Q comes from the odometry variances.
_NO_STATE_NOISE = np.zeros((0, 3, 3))


def range_jacobian(x: NDArray[np.float64], pairs: NDArray[np.int64]) -> NDArray[np.float64]:
    """Jacobian ``H`` ``(P, 3N)`` of the ranges ``h_ij = ||p_i - p_j||`` of ``pairs`` ``(P, 2)``.

    Row k holds the unit vector ``(p_i - p_j) / h_ij`` at UAV i's position columns and its
    negative at UAV j's; heading columns are zero. The two positions of a pair must differ.
    """
    positions = x.reshape(-1, 3)[:, :2]
    pairs = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    delta = positions[i] - positions[j]
    unit = delta / np.hypot(delta[:, 0], delta[:, 1])[:, None]
    rows = np.arange(pairs.shape[0])
    H = np.zeros((pairs.shape[0], positions.shape[0], 3))
    H[rows, i, :2] = unit
    H[rows, j, :2] = -unit
    return H.reshape(pairs.shape[0], -1)


class RangingEKF:
    """The paper's CRL filter: all poses of the group in one EKF, updated with pairwise ranges.

    Parameters
    ----------
    initial_poses
        ``(N, 3)`` poses at GNSS loss: x m, y m, heading rad.
    sigma_v_mps, sigma_yaw_rate_rps
        ``(N,)`` (or scalar) white-noise sigma of the speed (m/s) and yaw rate (rad/s) given to
        each :meth:`predict` call.
    initial_sigma_xy_m
        Initial position uncertainty per axis, m.
    initial_sigma_heading_rad
        Initial heading uncertainty, rad.
    gate_probability
        ``None`` (the default, as in the paper): every range is used. Otherwise a range whose
        normalized innovation squared exceeds the chi-square (1 dof) quantile of this
        probability is rejected and counted in :attr:`rejected_ranges`.

    Attributes
    ----------
    x
        ``(3N',)`` state ``[x1 y1 th1 ... xN' yN' thN']`` of the ``N'`` members, m and rad.
    P
        ``(3N', 3N')`` state covariance.
    group_size
        ``N``, the group the filter started with.
    members
        The UAVs in the state, ascending (all ``N`` until one is dropped).
    skipped_pairs
        Pairs left out because their predicted distance was below ``MIN_PREDICTED_RANGE_M``.
    rejected_ranges
        Ranges rejected by the innovation gate.
    nis_sum, nis_ranges
        The normalized innovation squared of every update so far, ``nu^T S^-1 nu``, summed,
        and the ranges it covers (its degrees of freedom): for a consistent filter
        ``nis_sum / nis_ranges`` is 1 on average.
    """

    def __init__(self, initial_poses: ArrayLike, sigma_v_mps: ArrayLike,
                 sigma_yaw_rate_rps: ArrayLike, initial_sigma_xy_m: float = INITIAL_SIGMA_XY_M,
                 initial_sigma_heading_rad: float = INITIAL_SIGMA_HEADING_RAD,
                 gate_probability: float | None = None) -> None:
        poses = np.array(initial_poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] == 0:
            raise ValueError(f"initial_poses must be (N, 3), got shape {poses.shape}")
        if gate_probability is not None and not 0 < gate_probability < 1:
            raise ValueError(f"gate_probability must lie in (0, 1), got {gate_probability}")
        n = poses.shape[0]
        self.x = poses.ravel()
        self.x[2::3] = wrap_angle(self.x[2::3])
        self.P = np.diag(np.tile([initial_sigma_xy_m**2, initial_sigma_xy_m**2,
                                  initial_sigma_heading_rad**2], n))
        # Per UAV, the covariance of the odometry (v, w): diag(sigma_v^2, sigma_w^2).
        self._odometry_variance = np.column_stack([
            np.broadcast_to(np.asarray(sigma_v_mps, dtype=np.float64), (n,)),
            np.broadcast_to(np.asarray(sigma_yaw_rate_rps, dtype=np.float64), (n,)),
        ]) ** 2
        self.gate_probability = gate_probability
        self._gate_threshold = (np.inf if gate_probability is None
                                else float(chdtri(1.0, 1.0 - gate_probability)))
        self.skipped_pairs = 0
        self.rejected_ranges = 0
        self.nis_sum = 0.0
        self.nis_ranges = 0
        self.group_size = n
        self.members = np.arange(n)
        self._index = np.arange(n)
        self.error_covariance: NDArray[np.float64] | None = None
        self._white_variance = np.zeros((n, 2))

    @property
    def n_uavs(self) -> int:
        """Number of UAVs in the state, ``N'``."""
        return self.x.size // 3

    @property
    def poses(self) -> NDArray[np.float64]:
        """``(N, 3)`` read-only estimated poses, x m, y m, heading rad; NaN rows for UAVs
        dropped. A view of the state while none is."""
        view = self._by_uav(self.x.reshape(-1, 3))
        view.flags.writeable = False
        return view

    def drop(self, uav: int) -> None:
        """Leave UAV ``uav`` out from now on: its rows and columns leave ``x`` and ``P``."""
        at = self._member(uav)
        keep = np.ones(self.x.size, dtype=bool)
        keep[3 * at: 3 * at + 3] = False
        self.x = self.x[keep]
        self.P = self.P[np.ix_(keep, keep)]
        self._odometry_variance = self._odometry_variance[self.members != uav]
        if self.error_covariance is not None:
            biases = np.ones(2 * self.members.size, dtype=bool)
            biases[2 * at: 2 * at + 2] = False
            rows = np.concatenate([keep, biases])
            self.error_covariance = self.error_covariance[np.ix_(rows, rows)]
            self._white_variance = self._white_variance[self.members != uav]
        self.members = self.members[self.members != uav]
        self._index = np.full(self.group_size, -1)
        self._index[self.members] = np.arange(self.members.size)

    def same_state(self, other: RangingEKF) -> bool:
        """Whether ``other`` holds this filter's state, settings and counters bit for bit, so
        that the same inputs would give both the same numbers from now on."""
        if vars(self).keys() != vars(other).keys():
            return False
        for name, value in vars(self).items():
            theirs = vars(other)[name]
            if isinstance(value, np.ndarray):
                if not (value.dtype == theirs.dtype and value.shape == theirs.shape
                        and value.tobytes() == theirs.tobytes()):
                    return False
            elif value != theirs:
                return False
        return True

    def _by_uav(self, rows: NDArray[np.float64]) -> NDArray[np.float64]:
        """Per-member rows as per-UAV rows of the group, NaN for the UAVs dropped."""
        if self.members.size == self.group_size:
            return rows.view()
        full = np.full((self.group_size, *rows.shape[1:]), np.nan)
        full[self.members] = rows
        return full

    def predict(self, speed_mps: ArrayLike, yaw_rate_rps: ArrayLike, dt_s: float,
                state_noise: NDArray[np.float64] | None = None) -> None:
        """Propagate every pose with its odometry ``(N,)`` over ``dt_s`` seconds (eq. 6).

        ``x = f(x, u)``; ``P = F P F^T + Q`` with ``Q = G diag(sigma_v^2, sigma_w^2) G^T``,
        or, when given, ``Q`` = the per-UAV 3x3 blocks ``state_noise`` ``(N, 3, 3)`` added to
        the state directly (the authors' tuning, see :func:`authors_state_noise`). Values of
        UAVs dropped are ignored.
        """
        self._own_arrays()
        _ekf_kernels.predict_group(self.x, self.P, *self._odometry(speed_mps, yaw_rate_rps),
                                   float(dt_s), self._odometry_variance,
                                   _state_noise(state_noise), self.members, self._index)

    def update_ranges(self, pairs: ArrayLike, ranges_m: ArrayLike,
                      sigma_range_m: ArrayLike) -> None:
        """Update with one radio step's ranges (eq. 7), all pairs in one batch; ``P`` by the
        Joseph form multiplied out (see the module's docstring).

        Parameters
        ----------
        pairs
            ``(P, 2)`` 0-based UAV indices of the ranged pairs (the paper: one matching);
            pairs with a UAV dropped are left out (counted in :attr:`skipped_pairs`).
        ranges_m
            ``(P,)`` measured distances, m.
        sigma_range_m
            ``(P,)`` (or scalar) range noise sigma, m.
        """
        ranges = _ranges(pairs, ranges_m, sigma_range_m)
        self._own_arrays()
        self._count(ranges[1].size, *_ekf_kernels.update_group_ranges(
            self.x, self.P, self._index, *ranges, MIN_PREDICTED_RANGE_M, self._gate_threshold))

    def track_error(self, sigma_v_mps: ArrayLike, sigma_yaw_rate_rps: ArrayLike,
                    bias_sigma_v_mps: ArrayLike, bias_sigma_yaw_rate_rps: ArrayLike) -> None:
        """From now on, propagate :attr:`error_covariance` too: the covariance of this
        filter's actual error and of the odometry's turn-on biases, given the odometry's true
        white-noise and bias sigmas ``(N,)`` (or scalars), whatever the filter's own model
        (:mod:`coopnav.estimation._error_covariance`). :meth:`predict_and_update` then also
        takes the ranges' true sigmas."""
        n = self.group_size

        def variance(*values: ArrayLike) -> NDArray[np.float64]:
            return np.column_stack([np.broadcast_to(np.asarray(v, dtype=np.float64), (n,))
                                    for v in values])[self.members] ** 2

        self._white_variance = variance(sigma_v_mps, sigma_yaw_rate_rps)
        self.error_covariance = _error_covariance.initial(
            self.P, variance(bias_sigma_v_mps, bias_sigma_yaw_rate_rps))

    def predict_and_update(self, speed_mps: ArrayLike, yaw_rate_rps: ArrayLike, dt_s: float,
                           state_noise: NDArray[np.float64] | None, pairs: ArrayLike,
                           ranges_m: ArrayLike, sigma_range_m: ArrayLike,
                           true_sigma_range_m: ArrayLike | None = None) -> None:
        """:meth:`predict`, then :meth:`update_ranges`, in one compiled call (a filter step
        of the cooperative estimator), with the same arguments and numbers. With
        :meth:`track_error`, the two steps are taken apart so that the error's covariance
        can follow, the ranges' true sigmas ``true_sigma_range_m`` (default: the filter's).

        Raises
        ------
        ValueError
            An array of the wrong shape.
        """
        if self.error_covariance is not None:
            self._step_tracking_error(speed_mps, yaw_rate_rps, dt_s, state_noise, pairs,
                                      ranges_m, sigma_range_m, true_sigma_range_m)
            return
        odometry = self._odometry(speed_mps, yaw_rate_rps)
        ranges = _ranges(pairs, ranges_m, sigma_range_m)
        self._own_arrays()
        self._count(ranges[1].size, *_ekf_kernels.predict_and_update(
            self.x, self.P, *odometry, float(dt_s), self._odometry_variance,
            _state_noise(state_noise), self.members, self._index, *ranges,
            MIN_PREDICTED_RANGE_M, self._gate_threshold))

    def _step_tracking_error(self, speed_mps: ArrayLike, yaw_rate_rps: ArrayLike, dt_s: float,
                             state_noise: NDArray[np.float64] | None, pairs: ArrayLike,
                             ranges_m: ArrayLike, sigma_range_m: ArrayLike,
                             true_sigma_range_m: ArrayLike | None) -> None:
        """:meth:`predict_and_update` with the error's covariance following: through the
        prediction's Jacobians, then through the update's gain, which is the kernel's
        (the same pairs kept, skipped and gated)."""
        assert self.error_covariance is not None
        speed, yaw_rate = self._odometry(speed_mps, yaw_rate_rps)
        F_blocks, G_blocks = motion.jacobians(self.x[2::3], speed[self.members],
                                              yaw_rate[self.members], float(dt_s))
        self.error_covariance = _error_covariance.predict(
            self.error_covariance, F_blocks, G_blocks, self._white_variance)
        self.predict(speed, yaw_rate, dt_s, state_noise)
        pairs_, z, sigma = _ranges(pairs, ranges_m, sigma_range_m)
        true_sigma = sigma if true_sigma_range_m is None else _group_values(
            true_sigma_range_m, z.size)
        used = self._gated(pairs_, z, sigma)
        if used.any():
            rows = self._index[pairs_[used]]
            H = range_jacobian(self.x, rows)
            innovation_covariance = H @ self.P @ H.T + np.diag(sigma[used] ** 2)
            gain = self.P @ H.T @ np.linalg.inv(innovation_covariance)
            self.error_covariance = _error_covariance.update(
                self.error_covariance, gain, H, true_sigma[used] ** 2)
        self.update_ranges(pairs_, z, sigma)

    def _gated(self, pairs: NDArray[np.int64], z: NDArray[np.float64],
               sigma: NDArray[np.float64]) -> NDArray[np.bool_]:
        """The ranges the kernel's update uses: both UAVs members, a predicted distance of
        at least ``MIN_PREDICTED_RANGE_M``, inside the gate (each against the prior)."""
        rows = self._index[pairs]
        used = (rows >= 0).all(axis=1)
        positions = self.x.reshape(-1, 3)[:, :2]
        delta = positions[rows[:, 0]] - positions[rows[:, 1]]
        distance = np.hypot(delta[:, 0], delta[:, 1])
        used &= distance >= MIN_PREDICTED_RANGE_M
        if not used.any() or not np.isfinite(self._gate_threshold):
            return used
        H = range_jacobian(self.x, rows[used])
        variance = np.einsum("ij,jk,ik->i", H, self.P, H) + sigma[used] ** 2
        inside = (z[used] - distance[used]) ** 2 <= self._gate_threshold * variance
        used[np.flatnonzero(used)[~inside]] = False
        return used

    def _odometry(self, speed_mps: ArrayLike, yaw_rate_rps: ArrayLike
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Speeds and yaw rates as ``(N,)`` arrays for the kernels."""
        return (_group_values(speed_mps, self.group_size),
                _group_values(yaw_rate_rps, self.group_size))

    def _count(self, given: int, left_out: int, skipped: int, rejected: int,
               nis: float) -> None:
        """Add a range update's counts: of the ``given`` pairs, those left out for a UAV
        dropped or skipped for a predicted distance too short, the ranges rejected by the
        gate, and the normalized innovation squared of the ranges used."""
        self.skipped_pairs += left_out + skipped
        self.rejected_ranges += rejected
        self.nis_sum += nis
        self.nis_ranges += given - left_out - skipped - rejected

    def _own_arrays(self) -> None:
        """Make ``x`` and ``P`` C-contiguous float64 arrays the kernels may write to (they
        may have been set from outside)."""
        for name in ("x", "P"):
            value = getattr(self, name)
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64
                    and value.flags.c_contiguous and value.flags.writeable
                    and value.flags.owndata):
                setattr(self, name, np.require(value, np.float64, ["C", "W", "O"]))

    def relative_positions(self, reference: int) -> NDArray[np.float64]:
        """``(N, 2)`` positions relative to UAV ``reference``, ``p_j - p_ref`` (eq. 9), m;
        NaN rows for UAVs dropped. ``reference`` must be a member."""
        positions = self.x.reshape(-1, 3)[:, :2]
        return self._by_uav(positions - positions[self._member(reference)])

    def rotation_variance(self) -> float:
        """Variance (rad^2) of the rotation error of the group shape: the mode ranges cannot
        observe (docs/method.md section 4).

        To first order the best-fit rotation of the shape's positions p_j about their
        centroid c by errors dp_j is ``theta = sum_j q_j x dp_j / sum_j |q_j|^2``, with
        ``q_j = p_j - c`` and ``x`` the 2-D cross product (a common shift of the group adds
        nothing, as ``sum_j q_j = 0``). So ``theta = w^T dx`` with ``w`` = ``(-q_y, q_x) / S``
        at UAV j's position columns, ``S = sum_j |q_j|^2``, and its variance is
        ``w^T P w``; with :meth:`track_error`, ``P`` is the error covariance (biases and true
        noise included). Zero for a group of one, or of UAVs all at one point.
        """
        positions = self.x.reshape(-1, 3)[:, :2]
        q = positions - positions.mean(axis=0)
        spread = float(np.sum(q * q))
        if self.n_uavs < 2 or spread == 0.0:
            return 0.0
        blocks = np.zeros((self.n_uavs, 3))
        blocks[:, 0], blocks[:, 1] = -q[:, 1] / spread, q[:, 0] / spread
        w = blocks.ravel()
        covariance = self.P if self.error_covariance is None else self.error_covariance
        return max(float(w @ covariance[:w.size, :w.size] @ w), 0.0)

    def relative_covariance(self, i: int, j: int) -> NDArray[np.float64]:
        """``(2, 2)`` covariance of ``p_i - p_j``, m^2: ``P_ii + P_jj - P_ij - P_ji`` (xy parts)."""
        i, j = self._member(i), self._member(j)
        blocks = self.P.reshape(self.n_uavs, 3, self.n_uavs, 3)[:, :2, :, :2]
        return np.asarray(blocks[i, :, i] + blocks[j, :, j] - blocks[i, :, j] - blocks[j, :, i])

    def _member(self, uav: int) -> int:
        """Position of UAV ``uav`` in the state."""
        if not 0 <= uav < self.group_size or self._index[uav] < 0:
            raise ValueError(f"UAV {uav} is not in the filter (members {self.members.tolist()})")
        return int(self._index[uav])

    def copy(self) -> RangingEKF:
        """An independent copy: state, covariance, settings and counters."""
        return copy.deepcopy(self)


def authors_state_noise(sigma_v_mps: ArrayLike, sigma_yaw_rate_rps: ArrayLike,
                        dt_s: float) -> NDArray[np.float64]:
    """The EKF process noise of the authors' MATLAB code (wvu-irl/Scalable-Framework-
    Cooperative-Localization, init_ekf.m), per UAV and ``dt_s`` of prediction.

    There Q = diag(sigma_v, sigma_v, sigma_w' / 100) Ts added to the state, the sigmas used
    as variances, with sigma_w' = 10 sigma_w below 0.5 deg/s; the ranges' R is
    updateTs * sigma_r (:func:`authors_range_sigma`). It trusts ranges more and odometry
    less than the noise does; it is what gives the paper's ~0.6 m distance errors.
    """
    sigma_v = np.asarray(sigma_v_mps, dtype=np.float64)
    sigma_w = np.asarray(sigma_yaw_rate_rps, dtype=np.float64)
    inflated_w = np.where(sigma_w < AUTHORS_YAW_INFLATION_BELOW_RPS, 10.0 * sigma_w, sigma_w)
    diagonal = np.stack([sigma_v, sigma_v, inflated_w / 100.0], axis=-1) * dt_s
    return np.asarray(diagonal[:, :, None] * np.eye(3))


def authors_range_sigma(sigma_range_m: ArrayLike, update_dt_s: float) -> NDArray[np.float64]:
    """Range sigma of the authors' code: R = updateTs * sigma_r (sigma_r used as a variance)."""
    return np.sqrt(np.asarray(sigma_range_m, dtype=np.float64) * update_dt_s)


def _state_noise(state_noise: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """``state_noise`` as the kernels take it: C-contiguous, ``(0, 3, 3)`` for none."""
    return _NO_STATE_NOISE if state_noise is None else np.ascontiguousarray(state_noise)


def _ranges(pairs: ArrayLike, ranges_m: ArrayLike, sigma_range_m: ArrayLike
            ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """A range update's ``(P, 2)`` pairs, ``(P,)`` ranges and ``(P,)`` sigmas (a scalar sigma
    repeated) as the kernels take them.

    Raises
    ------
    ValueError
        Not as many ranges as pairs.
    """
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    z = np.ascontiguousarray(ranges_m, dtype=np.float64).ravel()
    if z.size != pairs.shape[0]:
        raise ValueError(f"{pairs.shape[0]} pairs but {z.size} ranges")
    return pairs, z, _group_values(sigma_range_m, z.size)


def _group_values(values: ArrayLike, n: int) -> NDArray[np.float64]:
    """``values`` as a C-contiguous ``(n,)`` float64 array: ``(n,)`` as it is, a scalar
    repeated."""
    out = np.ascontiguousarray(values, dtype=np.float64)
    if out.shape == (n,):
        return out
    return np.ascontiguousarray(np.broadcast_to(out, (n,)))
