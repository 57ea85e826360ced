"""The magnetic likelihoods of the CML filter, each a residual term (docs/method.md section 4).

A particle's log-likelihood of the group's readings (Yang et al., 2020, eq. 18 for the
Gaussian) is a sum over the readings ``t_j`` of a term of their residuals against the map at
the particle's prediction of UAV ``j``, ``r_j = t_j - map(p_j)``::

    log L_p = -scale * sum_j cost(r_j, factor_j) + const

A likelihood is three functions: ``cost(residual, factor)``, the reading's term;
``factor(sigma, dof)``, its per-reading constant, computed once per update from the reading's
likelihood sigma (so that the particle loop multiplies, never divides); and ``scale(dof)``.
``cost`` and ``factor`` are numba functions (``inline="always"``): the compiled kernel
(:func:`coopnav.estimation.kernels.log_likelihood`) takes ``cost`` as an argument and inlines
it into its vectorized loop, and the NumPy backend (:mod:`coopnav.estimation.reference`)
calls its Python form on whole arrays, so ``cost`` must use only arithmetic and NumPy
functions that work on scalars and arrays alike. A new likelihood is a new entry of
:data:`LIKELIHOODS`; docs/method.md section 8 works one through.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numba
import numpy as np


class Likelihood(NamedTuple):
    """One magnetic likelihood: ``log L = -scale(dof) * sum_j cost(r_j, factor(s_j, dof))``,
    ``s_j`` the reading's likelihood sigma (nT), ``dof`` the setting ``likelihood_dof``."""

    cost: Any
    factor: Any
    scale: Callable[[float], float]


@numba.njit(inline="always", cache=True)
def gaussian_cost(residual, factor):
    """``r^2 / (2 s^2)``, with ``factor = 1 / (2 s^2)``."""
    return residual * residual * factor


@numba.njit(inline="always", cache=True)
def gaussian_factor(sigma, dof):
    """``1 / (2 s^2)`` (``dof`` unused)."""
    return 0.5 / (sigma * sigma)


def gaussian_scale(dof: float) -> float:
    """1."""
    return 1.0


@numba.njit(inline="always", cache=True)
def student_t_cost(residual, factor):
    """``log(1 + r^2 / (nu s^2))``, with ``factor = 1 / (nu s^2)``."""
    return np.log1p(residual * residual * factor)


@numba.njit(inline="always", cache=True)
def student_t_factor(sigma, dof):
    """``1 / (nu s^2)``."""
    return 1.0 / (dof * (sigma * sigma))


def student_t_scale(dof: float) -> float:
    """``(nu + 1) / 2``."""
    return 0.5 * (dof + 1.0)


#: The likelihoods by the name ``filter.likelihood`` gives them.
#:
#: ``gaussian``: the paper's (eq. 18). ``student-t``: the t density of ``nu`` degrees of
#: freedom and scale ``s``, whose heavy tails keep one outlying reading (or a patch of map
#: error) from wiping out the particles that match the others (Lange, Little and Taylor,
#: 1989, "Robust statistical modeling using the t distribution", JASA 84(408)).
LIKELIHOODS: dict[str, Likelihood] = {
    "gaussian": Likelihood(gaussian_cost, gaussian_factor, gaussian_scale),
    "student-t": Likelihood(student_t_cost, student_t_factor, student_t_scale),
}
