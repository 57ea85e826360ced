"""A particle filter's whole step in one compiled call: propagate, weigh, normalize.

Each of the three is a threaded kernel of its own (:func:`coopnav.estimation.kernels.propagate`,
:func:`~coopnav.estimation.kernels.log_likelihood` or its Student-t form,
:func:`coopnav.estimation._normalize.normalize_in_place`); called from here, they run one
after the other with no Python, and no call of numba's dispatcher, between them. A trial
makes one such step per filter and radio step, 288,000 in a per-vehicle hour of 16 UAVs.
"""

import numba

from coopnav.estimation import kernels
from coopnav.estimation._normalize import normalize_in_place


@numba.njit(cache=True)
def predict_and_weigh(state, speed, yaw_rate, dt, key, sigma_v, sigma_w, sigma_gamma,
                      step_gamma, rel_xy, readings, coefficient, half_nu_plus_one, student_t,
                      values, x0, y0, inv_dx, inv_dy, log_prior, log_w, weights, means):
    """:func:`~coopnav.estimation.kernels.propagate` of the particles ``state`` (rows x, y,
    heading, gamma, then the cosines and sines of heading and gamma), the log-likelihood of
    the readings into ``log_w`` (Student-t when ``student_t``: ``coefficient`` is then
    ``1 / (nu sigma^2)``, else ``1 / (2 sigma^2)``), and :func:`normalize_in_place` with
    ``log_prior``. Returns its ``(log_normalizer, ess)``."""
    kernels.propagate(state[0], state[1], state[2], state[3], state[4:8], speed, yaw_rate, dt,
                      key, sigma_v, sigma_w, sigma_gamma, step_gamma)
    if student_t:
        kernels.log_likelihood_student_t(state[0], state[1], state[6], state[7], rel_xy,
                                         readings, coefficient, half_nu_plus_one, values, x0,
                                         y0, inv_dx, inv_dy, log_w)
    else:
        kernels.log_likelihood(state[0], state[1], state[6], state[7], rel_xy, readings,
                               coefficient, values, x0, y0, inv_dx, inv_dy, log_w)
    return normalize_in_place(log_prior, log_w, weights, state, means)
