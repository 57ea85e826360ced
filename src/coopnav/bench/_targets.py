"""The performance targets of issues 7 and 18 and of the self-calibrating CML, judged against a
full run's figures."""

from __future__ import annotations

import operator
from collections.abc import Mapping
from typing import Any, NamedTuple

#: What a quick run's JSON and table say in place of the judgement.
NOT_JUDGED = "quick: targets not judged"
_COMPARE = {">=": operator.ge, "<=": operator.le}


class Target(NamedTuple):
    """``figure op limit``, e.g. ``kernel_speedup >= 30``."""

    figure: str
    op: str
    limit: float

    def describe(self) -> str:
        """The target as text, e.g. ``">= 30"``."""
        return f"{self.op} {self.limit:g}"

    def met(self, value: float) -> bool:
        """Whether ``value`` meets the target."""
        return bool(_COMPARE[self.op](value, self.limit))


#: Targets on the 2-core development machine (issue 7, "Targets on this 2-core machine";
#: issue 18, the trials beside other programs; the self-calibrating CML, a filter step with the
#: offsets estimated at most 1.5 times the step without; the step with the map's error states
#: too is measured, not judged).
TARGETS = (
    Target("kernel_updates_per_s", ">=", 6e8),
    Target("kernel_speedup", ">=", 30.0),
    Target("trial_tracked_s", "<=", 15.0),
    Target("trial_per_vehicle_s", "<=", 120.0),
    Target("trial_n64_tracked_s", "<=", 60.0),
    Target("mc_speedup_2_workers", ">=", 1.8),
    Target("peak_rss_mb", "<=", 1500.0),
    Target("startup_s", "<=", 3.0),
    Target("trial_tracked_loaded_slowdown", "<=", 1.6),
    Target("trial_per_vehicle_loaded_slowdown", "<=", 1.6),
    Target("trial_tracked_low_priority_slowdown", "<=", 1.3),
    Target("filter_offsets_step_ratio", "<=", 1.5),
)


def judge_targets(figures: Mapping[str, Any], quick: bool) -> dict[str, Any]:
    """The targets whose figure is in ``figures``, each with its value and met or not.

    A quick run is not judged: its figures come from smaller problems than the targets'.
    """
    if quick:
        return {"judged": False, "note": NOT_JUDGED, "figures": {}}
    judged = {
        target.figure: {"target": target.describe(), "value": figures[target.figure],
                        "met": target.met(figures[target.figure])}
        for target in TARGETS if target.figure in figures
    }
    met = sum(entry["met"] for entry in judged.values())
    return {"judged": True, "note": f"{met} of {len(judged)} targets met", "figures": judged}
