"""A description of the machine and software a benchmark ran on, stored with its figures."""

from __future__ import annotations

import os
import platform
from importlib import metadata
from typing import Any

import numba
import numpy as np

from coopnav._environment import vector_width
from coopnav.provenance import cpu_model

#: Environment variables that set thread pools (numba's, OpenMP's, the BLAS libraries').
THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER", "OMP_NUM_THREADS",
                    "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "GOMP_SPINCOUNT")


def threading_layer() -> str:
    """numba's threading layer; known only once a parallel kernel has run in this process."""
    try:
        return str(numba.threading_layer())
    except ValueError:
        return "not started (no parallel kernel has run)"


def describe_machine() -> dict[str, Any]:
    """Cores, CPU model, numba's threads, layer and vector width, OMP_WAIT_POLICY and the
    other thread variables that are set, and the versions of Python, numpy, numba and
    coopnav."""
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    return {
        "cpu_model": cpu_model(),
        "cores": os.cpu_count(),
        "cores_available": len(affinity) if affinity is not None else os.cpu_count(),
        "numba_threads": numba.get_num_threads(),
        "numba_threading_layer": threading_layer(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "numba_vector_width": vector_width(os.environ),
        "thread_variables": {name: os.environ[name] for name in THREAD_VARIABLES
                             if name in os.environ},
        "coopnav_version": metadata.version("coopnav"),
        "numba_version": numba.__version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "platform": platform.platform(),
    }
