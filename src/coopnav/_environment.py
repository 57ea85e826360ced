"""Settings of numba and its OpenMP threads that must be made before either starts.

Importing coopnav sets none of them: they would change any other numba or OpenMP code in
the user's process. coopnav's own entry points make them in their processes before numba is
imported: the command line (:func:`apply`) and its Monte Carlo workers (:func:`start_worker`,
:func:`worker_environ`). Each leaves alone what the user has set. This module imports
nothing that imports numba, nor does ``import coopnav``, so an entry point can come first.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Mapping, MutableMapping

#: libgomp's spin count before an idle thread sleeps (its default: 300,000 spins).
SPIN_COUNT = "3000000"
#: LLVM's x86 tuning feature that keeps loops at 256-bit vectors on CPUs with 512-bit ones.
PREFER_256_BIT = "prefer-256-bit"
#: The feature string coopnav set for numba, so a child process on another machine (a
#: cluster job inherits its submitter's environment) tells it from the user's own and sets
#: its host's.
OWN_FEATURES = "COOPNAV_NUMBA_CPU_FEATURES"
#: Variables by which the user chooses numba's target CPU; coopnav then sets none.
USER_TARGET = ("NUMBA_CPU_NAME", "NUMBA_ENABLE_AVX")


def set_thread_wait(environ: MutableMapping[str, str]) -> None:
    """Let numba's OpenMP threads spin :data:`SPIN_COUNT` times (some 50 ms) before sleeping,
    unless the user set ``GOMP_SPINCOUNT`` or ``OMP_WAIT_POLICY``.

    A trial calls its kernels a few times every radio step, a fraction of a millisecond
    apart, and a sleeping thread takes tens of microseconds to wake, a good part of a
    10,000-particle kernel call. Three million spins keep the threads awake through a
    trial's Python between the calls, and let them sleep soon after the process stops
    calling kernels, so they take no core from a Monte Carlo pool's workers (one thread
    each) or other jobs for long. libgomp lets ``GOMP_SPINCOUNT`` override a wait policy, so
    a policy the user set is kept by setting nothing.
    """
    if "OMP_WAIT_POLICY" not in environ:
        environ.setdefault("GOMP_SPINCOUNT", SPIN_COUNT)


def set_vector_width(environ: MutableMapping[str, str], host_features: Callable[[], str]
                     ) -> None:
    """On a CPU with AVX-512, let numba compile loops to 512-bit vectors.

    LLVM's tuning for such CPUs prefers 256-bit vectors, and numba compiles for the host
    with it. The kernels' loops (a particle in each lane) run 13-26 % faster at 512 bits on
    the development machine (``coopnav bench --only floor``), with bit-identical results:
    no loop reduces across lanes (the weights' sums take one fixed order,
    :mod:`coopnav.estimation._normalize`), and numba contracts no multiply-add without
    fastmath. The width may differ between processes (numba fixes its target when first
    imported), and the numbers must not.

    ``NUMBA_CPU_FEATURES`` becomes the host's features (``host_features()``, LLVM's
    comma-separated list) with ``-prefer-256-bit`` added, and :data:`OWN_FEATURES` records
    the value. Nothing is set when the user chose the target (``NUMBA_CPU_FEATURES`` other
    than coopnav's own, or any of :data:`USER_TARGET`); a value inherited from coopnav on
    another machine is replaced by this host's, or removed when this host has no AVX-512.
    """
    given = environ.get("NUMBA_CPU_FEATURES")
    if any(name in environ for name in USER_TARGET) or (
            given is not None and given != environ.get(OWN_FEATURES)):
        return
    features = host_features()
    if "+avx512f" in features.split(","):
        value = f"{features},-{PREFER_256_BIT}"
        environ["NUMBA_CPU_FEATURES"] = environ[OWN_FEATURES] = value
    else:
        environ.pop("NUMBA_CPU_FEATURES", None)
        environ.pop(OWN_FEATURES, None)


def vector_width(environ: Mapping[str, str]) -> str:
    """How numba's target was chosen, for a benchmark's record: ``"512-bit (coopnav)"``,
    ``"user's choice"`` or ``"LLVM's default"``."""
    given = environ.get("NUMBA_CPU_FEATURES")
    if given is not None and given == environ.get(OWN_FEATURES):
        return "512-bit (coopnav)"
    if given is not None or any(name in environ for name in USER_TARGET):
        return "user's choice"
    return "LLVM's default"


def llvm_host_features() -> str:
    """The host CPU's features as LLVM lists them (``""`` where LLVM cannot tell)."""
    import llvmlite.binding as llvm

    try:
        return str(llvm.get_host_cpu_features().flatten())
    except RuntimeError:
        return ""



def apply() -> bool:
    """Make :func:`set_thread_wait`'s and :func:`set_vector_width`'s settings in this
    process's environment, where its children inherit them; True if made.

    Nothing is set once numba is imported: numba would keep the target it started with while
    the environment (and a benchmark's record of it) told another.
    """
    if "numba" in sys.modules:
        return False
    set_thread_wait(os.environ)
    set_vector_width(os.environ, llvm_host_features)
    return True


def start_worker() -> None:
    """Start a Monte Carlo worker process: :func:`apply`'s settings and one numba thread, as
    the workers share the cores already.

    A pool's processes run it first, a Dask worker before its trials. ``NUMBA_NUM_THREADS``
    is set only while numba is not imported yet: once it is, numba rereads the variable at
    every compilation and refuses a value other than the one its thread pool started with, so
    a later change fails every cold compile; the thread count is then set by
    ``numba.set_num_threads`` (for the calling thread).
    """
    if apply():
        os.environ["NUMBA_NUM_THREADS"] = "1"
    import numba

    numba.set_num_threads(1)


def ignore_interrupts() -> None:
    """Ignore SIGINT in this (a local Dask worker's) process. A Ctrl-C at a terminal reaches
    the whole process group; the batch's own process stops the batch, then the cluster."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_environ() -> dict[str, str]:
    """The variables to give the processes of a local Dask cluster, which start before any of
    coopnav's code runs in them: :func:`apply`'s settings for this host (those this
    process's environment lacks) and ``NUMBA_NUM_THREADS=1``."""
    environ = dict(os.environ)
    set_thread_wait(environ)
    set_vector_width(environ, llvm_host_features)
    added = {name: value for name, value in environ.items() if os.environ.get(name) != value}
    return {**added, "NUMBA_NUM_THREADS": "1"}
