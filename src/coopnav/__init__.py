"""coopnav: cooperative navigation of UAV groups with ranging and magnetic anomaly maps."""

import os

# numba's OpenMP threads wait for the next parallel kernel call by spinning, then by
# sleeping (GNU libgomp: GOMP_SPINCOUNT spins, 300,000 by default; none with
# OMP_WAIT_POLICY=PASSIVE). A trial calls its kernels a few times every radio step, a
# fraction of a millisecond apart, and a sleeping thread takes tens of microseconds to wake,
# a good part of a 10,000-particle kernel call. Three million spins (some 50 ms) keep the
# threads awake through a trial's Python between the calls, and let them sleep soon after
# the process stops calling kernels, so they take no core from a Monte Carlo pool's workers
# (one thread each) or other jobs for long. A wait policy the user sets is left alone (libgomp
# lets GOMP_SPINCOUNT override it).
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ.setdefault("GOMP_SPINCOUNT", "3000000")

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
