"""The covariance of a ranging EKF's actual error, with the odometry's turn-on biases.

The EKF models the odometry as white noise (and, with the authors' tuning, not even that
noise); the sensors also carry turn-on biases b, constant over a flight. To first order its
error e = x_hat - x and the biases evolve as a linear system driven by the true noises
(a covariance analysis of a filter whose model differs from the truth; Gelb, Applied Optimal
Estimation, 1974, chapter 7):

- prediction: ``e = F e + G b + G w``, ``w`` the odometry's white noise;
- update: ``e = (I - K H) e + K v``, ``K`` the filter's own gain, ``v`` the true range noise.

The state is ``[e (3N), b (2N)]`` (per UAV: x, y, heading; speed, yaw-rate bias). Its
covariance says how far the EKF's shape really rotates, which its own ``P`` does not
(docs/method.md section 4).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def initial(P: NDArray[np.float64], bias_variance: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[e, b]``'s covariance at the start: the filter's ``P`` (its error is what it
    assumes), the biases' variances ``(N, 2)``, uncorrelated."""
    m = P.shape[0]
    out = np.zeros((m + bias_variance.size, m + bias_variance.size))
    out[:m, :m] = P
    out[m:, m:] = np.diag(bias_variance.ravel())
    return out


def predict(covariance: NDArray[np.float64], F_blocks: NDArray[np.float64],
            G_blocks: NDArray[np.float64], white_variance: NDArray[np.float64]
            ) -> NDArray[np.float64]:
    """Through one prediction: ``F_blocks`` ``(N, 3, 3)`` and ``G_blocks`` ``(N, 3, 2)`` the
    motion Jacobians, ``white_variance`` ``(N, 2)`` the odometry's true white variances.

    ``Phi S Phi^T + Q`` with ``Phi = [[F, G], [0, I]]`` block by block (``F`` and ``G`` are
    block diagonal), so a step costs ``O(N^2)``, not the ``O(N^3)`` of dense products
    (``S`` symmetric: ``Phi S Phi^T = Phi (Phi S)^T``)."""
    moved = _transition(_transition(covariance, F_blocks, G_blocks).T, F_blocks, G_blocks)
    n = F_blocks.shape[0]
    noise = (G_blocks * white_variance[:, None, :]) @ G_blocks.transpose(0, 2, 1)
    for a in range(n):
        moved[3 * a:3 * a + 3, 3 * a:3 * a + 3] += noise[a]
    return _symmetric(moved)


def _transition(covariance: NDArray[np.float64], F_blocks: NDArray[np.float64],
                G_blocks: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Phi @ covariance``: each UAV's error rows through its ``F`` block, plus its bias
    rows through its ``G`` block; the bias rows as they are."""
    n = F_blocks.shape[0]
    m = 3 * n
    out = covariance.copy()
    errors = covariance[:m].reshape(n, 3, -1)
    biases = covariance[m:].reshape(n, 2, -1)
    out[:m] = (F_blocks @ errors + G_blocks @ biases).reshape(m, -1)
    return out


def update(covariance: NDArray[np.float64], gain: NDArray[np.float64],
           H: NDArray[np.float64], range_variance: NDArray[np.float64]) -> NDArray[np.float64]:
    """Through one range update with the filter's gain ``(3N, P)`` and Jacobian ``(P, 3N)``
    and the ranges' true variances ``(P,)``.

    ``A S A^T + K R K^T`` with ``A = I - [K; 0] [H, 0]``, multiplied out in terms of
    ``H S`` (``P`` rows): ``S - K HS - (K HS)^T + K (HS H^T + R) K^T``."""
    m = gain.shape[0]
    spread = np.zeros((covariance.shape[0], gain.shape[1]))
    spread[:m] = gain
    hs = H @ covariance[:m]
    correction = spread @ hs
    inner = hs[:, :m] @ H.T + np.diag(range_variance)
    return _symmetric(covariance - correction - correction.T + spread @ inner @ spread.T)


def _symmetric(covariance: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(S + S^T) / 2``: rounding leaves a covariance a little asymmetric, and the
    products above, which take it for symmetric, would let that grow."""
    return np.asarray(0.5 * (covariance + covariance.T))
