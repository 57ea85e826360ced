"""Where the particle filter's loops run: compiled (numba) or NumPy (docs/method.md section 4).

A backend is four functions of the same signatures, which write their results in place:
``weighing_inputs`` (the usable readings and their likelihood factors), ``log_likelihood``
(the weights' loop), ``propagate`` (the motion's loop) and ``normalize`` (the new weights,
their effective sample size and weighted means). ``"numba"`` is
:mod:`coopnav.estimation.kernels`; ``"numpy"`` is :mod:`coopnav.estimation.reference`, which
draws the same noise stream and gives the same trial within 1e-9 (the order of its sums and
its sines differ in the last bits), slowly: the place to try a new model first
(``filter.backend = "numpy"``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from coopnav.estimation import kernels, reference
from coopnav.estimation._filter_inputs import weighing_inputs
from coopnav.estimation._normalize import normalize_in_place


@dataclass
class Backend:
    """The particle filter's loops (:mod:`coopnav.estimation.kernels` for the signatures).

    A filter calls them through its backend's attributes, so a profiler may wrap one in place
    (``coopnav bench``'s breakdown does).
    """

    weighing_inputs: Callable[..., tuple]
    log_likelihood: Callable[..., None]
    propagate: Callable[..., None]
    normalize: Callable[..., tuple[float, float]]


#: The backends by the name ``filter.backend`` gives them.
BACKENDS: dict[str, Backend] = {
    "numba": Backend(weighing_inputs, kernels.log_likelihood, kernels.propagate,
                     normalize_in_place),
    "numpy": Backend(reference.weighing_inputs, reference.log_likelihood, reference.propagate,
                     reference.normalize),
}
