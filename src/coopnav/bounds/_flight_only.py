"""The bound of a scenario without its filters: fly the truth and the measurements only,
then compute the group's PCRB (``coopnav bound``).

The trial is flown with ``estimator = "dead-reckoning"``, so no particle filter or EKF runs;
the controller then steers on dead reckoning instead of on the filters' estimates, so the
truth drifts off its lanes as dead reckoning does (a what-if figure, not that of the filtered
flight). The bound itself is that of the scenario as given: its readings carry the offsets the
given config's filters would estimate (:func:`bound_offsets` of the original config, not of
the dead-reckoning one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from coopnav.bounds._pcrb import Bound, trial_bound

if TYPE_CHECKING:
    from coopnav.config import Config
    from coopnav.maps import MagneticMap
    from coopnav.simulation import TrialRecord

#: Keys of :meth:`FlightBound.summary` that are averaged over trials by ``coopnav bound``.
FLIGHT_BOUND_KEYS = ("crlb_drms_m", "crlb_drms_all_m", "crlb_final_m",
                     "dr_mean_position_error_m", "bound_wall_time_s", "flight_wall_time_s")


@dataclass(frozen=True)
class FlightBound:
    """A filterless flight (``record``, its config the dead-reckoning one) and the bound of
    the scenario along it."""

    record: TrialRecord
    bound: Bound

    def summary(self) -> dict[str, Any]:
        """``n_uavs``, ``duration_s`` and the :data:`FLIGHT_BOUND_KEYS`: the tracked UAV's
        bound averaged over time (``crlb_drms_m``, as ``summary.json``'s), over time and the
        UAVs still flying (``crlb_drms_all_m``), at the last step (``crlb_final_m``), its dead
        reckoning's mean error, and the seconds of the bound and of the flight, m and s."""
        from coopnav.metrics import flying, position_errors_m

        record, bound = self.record, self.bound
        tracked = record.config.scenario.tracked_uav
        present = flying(record, record.time_s)
        dr_errors = position_errors_m(record.dead_reckoning, record.truth)
        return {
            "n_uavs": record.config.scenario.n_uavs,
            "duration_s": float(record.time_s[-1]),
            "crlb_drms_m": bound.mean_m(tracked),
            "crlb_drms_all_m": bound.mean_all_m(present),
            "crlb_final_m": float(bound.position_sigma_m[-1, tracked]),
            "dr_mean_position_error_m": float(dr_errors[:, tracked].mean()),
            "bound_wall_time_s": bound.wall_time_s,
            "flight_wall_time_s": record.wall_time_s,
        }


def flight_bound(config: Config, seed: int | np.random.SeedSequence,
                 navigation_map: MagneticMap,
                 progress: Callable[[int, int], None] | None = None) -> FlightBound:
    """Fly ``config`` with ``seed`` over ``navigation_map`` with no filters (dead reckoning
    steers) and compute the bound of ``config``'s sensors and offsets along that flight, over
    the world the trial flew in (the same ``map_error`` stream)."""
    from coopnav.config import validate_config
    from coopnav.seeding import stream
    from coopnav.simulation import run_trial
    from coopnav.world import build_world

    data = config.model_dump(mode="json")
    data["estimator"] = "dead-reckoning"
    data["output"]["bound"] = False
    flown = validate_config(data, where="config")
    record = run_trial(flown, seed, navigation_map, progress=progress)
    world = build_world(config, navigation_map, stream(seed, "map_error"))
    # The bound of the scenario as given: its offsets, not the dead-reckoning config's.
    bound = trial_bound(replace(record, config=config), world)
    return FlightBound(record=record, bound=bound)
