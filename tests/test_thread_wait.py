"""Importing coopnav sets numba's OpenMP spin count unless the user chose a wait policy."""

import os
import subprocess
import sys

import pytest

SCRIPT = "import os, coopnav; print(os.environ.get('GOMP_SPINCOUNT', 'unset'))"


@pytest.mark.parametrize("given, expected", [
    ({}, "3000000"),
    ({"GOMP_SPINCOUNT": "0"}, "0"),
    ({"OMP_WAIT_POLICY": "PASSIVE"}, "unset"),
])
def test_spin_count_after_import(given, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    done = subprocess.run([sys.executable, "-c", SCRIPT], env={**env, **given},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == expected
