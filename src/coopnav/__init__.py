"""coopnav: cooperative navigation of UAV groups with ranging and magnetic anomaly maps.

The public names are imported on first use, so ``import coopnav`` loads no numba: coopnav's
entry points (the command line, its workers) set numba's environment before it starts
(:mod:`coopnav._environment`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from coopnav.config import Config, resolve_config
    from coopnav.errors import CoopnavError, MapFileError
    from coopnav.maps import MagneticMap, SourceGrid, default_map, load_map, read_grid
    from coopnav.metrics import summarize
    from coopnav.simulation import TrialRecord, run_trial
    from coopnav.world import load_navigation_map

#: The module of each public name.
_MODULES = {
    "Config": "coopnav.config",
    "CoopnavError": "coopnav.errors",
    "MagneticMap": "coopnav.maps",
    "MapFileError": "coopnav.errors",
    "SourceGrid": "coopnav.maps",
    "TrialRecord": "coopnav.simulation",
    "default_map": "coopnav.maps",
    "load_map": "coopnav.maps",
    "load_navigation_map": "coopnav.world",
    "read_grid": "coopnav.maps",
    "resolve_config": "coopnav.config",
    "run_trial": "coopnav.simulation",
    "summarize": "coopnav.metrics",
}

__all__ = [
    "Config",
    "CoopnavError",
    "MagneticMap",
    "MapFileError",
    "SourceGrid",
    "TrialRecord",
    "default_map",
    "load_map",
    "load_navigation_map",
    "read_grid",
    "resolve_config",
    "run_trial",
    "summarize",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """Import public name ``name`` from its module."""
    if name not in _MODULES:
        raise AttributeError(f"module 'coopnav' has no attribute {name!r}")
    value = getattr(importlib.import_module(_MODULES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_MODULES})
