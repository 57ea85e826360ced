"""Vehicles: the bicycle model, reference lanes and speeds, the line-following controller."""

from coopnav.vehicles._bicycle import advance, per_uav, yaw_rate
from coopnav.vehicles._controller import steering, wrap_angle
from coopnav.vehicles._reference import ReferenceLanes, make_lanes, max_along_track_m

__all__ = [
    "ReferenceLanes",
    "advance",
    "make_lanes",
    "max_along_track_m",
    "per_uav",
    "steering",
    "wrap_angle",
    "yaw_rate",
]
