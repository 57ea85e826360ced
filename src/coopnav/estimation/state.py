"""The particle filter's state: its components and the rows of the particle array
(docs/method.md section 4).

The CML filter's state is ``p = [x, y, theta, gamma]`` (Yang et al., 2020, section III.C):
the UAV's position and heading, and the rotation error ``gamma`` of the group shape that the
ranging EKF hands over. The particles are the columns of one array, one row per quantity,
laid out by a :class:`StateLayout`: the linear states first, then the cosine and sine of
each angle (the propagation keeps them, the weights and the circular means reuse them),
then the angles. The estimate is the weighted mean of the rows before the angles, each
angle's the direction of its mean cosine and sine. Resampling moves whole columns, so every
row travels with its particle.

Code reads rows by name (``layout.row("gamma")``), never by number, so a state added to the
layout (docs/method.md section 8 shows how) reaches the propagation, the weights, the
estimate and the covariance without another change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class StateLayout:
    """The rows of a particle array: ``linear`` states, the angles' cosines and sines, the
    ``angles``.

    Attributes
    ----------
    linear
        Names of the states averaged as they are (m, or the state's unit).
    angles
        Names of the angular states (rad), averaged on the circle.
    """

    linear: tuple[str, ...] = ("x", "y")
    angles: tuple[str, ...] = ("heading", "gamma")

    @cached_property
    def rows(self) -> tuple[str, ...]:
        """Every row's name, in order: ``cos_<angle>`` and ``sin_<angle>`` for the angles'
        cosines and sines."""
        trig = tuple(f"{f}_{angle}" for angle in self.angles for f in ("cos", "sin"))
        return (*self.linear, *trig, *self.angles)

    @property
    def states(self) -> tuple[str, ...]:
        """The state's components, in the order of :meth:`estimate`."""
        return (*self.linear, *self.angles)

    @property
    def n_rows(self) -> int:
        """Rows of the particle array."""
        return len(self.rows)

    @property
    def n_mean_rows(self) -> int:
        """The leading rows whose weighted means give the estimate: the linear states and the
        angles' cosines and sines."""
        return len(self.linear) + 2 * len(self.angles)

    @cached_property
    def _index(self) -> dict[str, int]:
        return {name: k for k, name in enumerate(self.rows)}

    def row(self, name: str) -> int:
        """The row of ``name`` (a state, or ``cos_<angle>`` / ``sin_<angle>``)."""
        try:
            return self._index[name]
        except KeyError:
            raise ValueError(f"no row {name!r} in the particle state; rows: "
                             f"{', '.join(self.rows)}") from None

    def state_rows(self, names: tuple[str, ...]) -> NDArray[np.intp]:
        """The rows of the states ``names``, in order."""
        return np.array([self.row(name) for name in names], dtype=np.intp)

    def trig_rows(self, angle: str) -> slice:
        """The rows of ``cos_<angle>`` and ``sin_<angle>``, as a slice."""
        first = self.row(f"cos_{angle}")
        return slice(first, first + 2)

    def estimate(self, means: NDArray[np.float64], names: tuple[str, ...]) -> NDArray[np.float64]:
        """The states ``names`` from the weighted means of the first :attr:`n_mean_rows`
        rows: a linear state's mean, an angle's ``atan2`` of its mean sine and cosine, in
        (-pi, pi]."""
        values = means.tolist()
        out = []
        for name in names:
            if name in self.angles:
                out.append(math.atan2(values[self.row(f"sin_{name}")],
                                      values[self.row(f"cos_{name}")]))
            else:
                out.append(values[self.row(name)])
        return np.array(out)

    def fill_trig(self, state: NDArray[np.float64]) -> None:
        """Set the cosine and sine rows of ``state`` from its angle rows."""
        for angle in self.angles:
            values = state[self.row(angle)]
            state[self.trig_rows(angle)] = np.cos(values), np.sin(values)


#: The CML filter's layout: x, y, cos and sin of heading and of gamma, heading, gamma.
CML_LAYOUT = StateLayout()
