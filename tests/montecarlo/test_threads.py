"""Workers limited to one numba thread still compile: a cold cache must not break trials."""

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = """
import numba
import numpy as np
from coopnav._environment import start_worker
start_worker()
from coopnav.maps._interp import BILINEAR, interpolate_points
values = np.arange(16.0).reshape(4, 4)
out = np.empty(3)
interpolate_points(values, 0.0, 0.0, 1.0, 1.0, np.full(3, 1.5), np.full(3, 1.5), BILINEAR,
                   False, out)
assert np.allclose(out, 7.5), out
print(numba.get_num_threads())
"""


def test_one_thread_after_numba_import_with_a_cold_cache(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "COOPNAV_CACHE_DIR": str(tmp_path / "maps")}
    env.pop("NUMBA_NUM_THREADS", None)
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "1"
