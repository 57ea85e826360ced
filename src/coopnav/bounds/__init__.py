"""The group's accuracy limit: the posterior Cramer-Rao bound of a flight, centralized
(docs/method.md section 10)."""

from coopnav.bounds._flight_only import FLIGHT_BOUND_KEYS, FlightBound, flight_bound
from coopnav.bounds._kernels import uav_transition
from coopnav.bounds._pcrb import (
    UAV_STATES,
    Bound,
    Flight,
    Noise,
    bound_offsets,
    group_bound,
    state_names,
    trial_bound,
)

__all__ = [
    "FLIGHT_BOUND_KEYS",
    "UAV_STATES",
    "Bound",
    "Flight",
    "FlightBound",
    "Noise",
    "bound_offsets",
    "flight_bound",
    "group_bound",
    "state_names",
    "trial_bound",
    "uav_transition",
]
