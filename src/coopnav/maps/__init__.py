"""Magnetic anomaly maps: the map type, file formats, interpolation, continuation, synthesis.

Gridding scattered surveys and the spectrum fit load on first use: they pull in pandas,
harmonica and scipy.signal, a second of start-up that a flight does not need.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from coopnav.maps._interp import (
    bicubic_at,
    bicubic_gradient_at,
    bilinear_at,
    bilinear_gradient_at,
)
from coopnav.maps._loaders import load_map, read_grid, sniff_format
from coopnav.maps._map import KernelGrid, MagneticMap
from coopnav.maps._projection import metric_crs
from coopnav.maps._source import SourceGrid
from coopnav.maps._synthetic import default_map, synthetic_map
from coopnav.maps._upward import upward_continue

if TYPE_CHECKING:
    from coopnav.maps._gridding import GriddingResult, grid_survey
    from coopnav.maps._spectrum import fit_crustal_spectrum, radial_power_spectrum
    from coopnav.maps._survey import read_survey

#: The names loaded on first use, by module.
_LAZY = {
    "GriddingResult": "coopnav.maps._gridding",
    "grid_survey": "coopnav.maps._gridding",
    "fit_crustal_spectrum": "coopnav.maps._spectrum",
    "radial_power_spectrum": "coopnav.maps._spectrum",
    "read_survey": "coopnav.maps._survey",
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)

__all__ = [
    "GriddingResult",
    "KernelGrid",
    "MagneticMap",
    "SourceGrid",
    "bicubic_at",
    "bicubic_gradient_at",
    "bilinear_at",
    "bilinear_gradient_at",
    "default_map",
    "fit_crustal_spectrum",
    "grid_survey",
    "load_map",
    "metric_crs",
    "radial_power_spectrum",
    "read_grid",
    "read_survey",
    "sniff_format",
    "synthetic_map",
    "upward_continue",
]
