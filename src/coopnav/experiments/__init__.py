"""The paper's studies (``coopnav reproduce NAME``): cases, batches and tables."""

from coopnav.experiments import (
    distance_error,
    faults,
    group_size,
    map_resolution,
    schedule,
    sensitivity,
)
from coopnav.experiments._spec import (
    ALL,
    STUDIES,
    Study,
    StudyResult,
    get_study,
    register,
    run_study,
)

__all__ = [
    "ALL",
    "STUDIES",
    "Study",
    "StudyResult",
    "distance_error",
    "faults",
    "get_study",
    "group_size",
    "map_resolution",
    "register",
    "run_study",
    "schedule",
    "sensitivity",
]
