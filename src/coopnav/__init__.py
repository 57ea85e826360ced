"""coopnav: cooperative navigation of UAV groups with ranging and magnetic anomaly maps."""

# First: it sets numba's and OpenMP's environment, which must be in place before numba starts.
from coopnav import _environment  # noqa: F401
from coopnav.config import Config, resolve_config
from coopnav.errors import CoopnavError, MapFileError
from coopnav.maps import MagneticMap, SourceGrid, default_map, load_map, read_grid
from coopnav.metrics import summarize
from coopnav.simulation import TrialRecord, run_trial
from coopnav.world import load_navigation_map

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
