"""coopnav's own entry points (the command line, its Monte Carlo workers) set numba's OpenMP
spin count and, on AVX-512 hosts, 512-bit vectors, unless the user chose otherwise; importing
coopnav sets nothing."""

import os
import subprocess
import sys

import numpy as np
import pytest

from coopnav._environment import (
    OWN_FEATURES,
    SPIN_COUNT,
    llvm_host_features,
    set_vector_width,
    vector_width,
    worker_environ,
)
from coopnav.montecarlo import Backend, worker_session

AVX512_HOST = "+sse2,+avx2,+avx512f,+avx512dq"
AVX2_HOST = "+sse2,+avx2,-avx512f"
OWNED = f"{AVX512_HOST},-prefer-256-bit"
#: Every public module imported: the environment must be the same after as before.
IMPORT_SCRIPT = """
import os
before = dict(os.environ)
import coopnav, coopnav.simulation, coopnav.montecarlo, coopnav.bench, coopnav.experiments
from coopnav import run_trial
changed = sorted(k for k in {*before, *os.environ} if before.get(k) != os.environ.get(k))
print(changed)
"""
#: The command line with one more command that shows what numba and OpenMP were given, on a
#: host that claims AVX-512 (argv[1]: "avx512") or none.
CLI_SCRIPT = """
import os, sys
from coopnav import _environment
from coopnav.cli import app
assert "numba" not in sys.modules, "numba was imported before the command line started"
if sys.argv[1] == "avx512":
    _environment.llvm_host_features = lambda: "+sse2,+avx2,+avx512f"

@app.command("probe")
def probe():
    from numba.core import config
    print(os.environ.get("GOMP_SPINCOUNT", "unset"), config.CPU_FEATURES)

app(["probe"])
"""
#: Both kernels on fixed inputs, in a fresh cache so they compile for this process's target,
#: with the settings of coopnav's entry points.
KERNEL_SCRIPT = """
import sys, numpy as np
from coopnav._environment import apply
apply()
from coopnav.estimation import kernels
m = 3001
rng = np.random.default_rng(5)
x, y = rng.normal(500.0, 80.0, m), rng.normal(400.0, 80.0, m)
heading, gamma = rng.uniform(-3, 3, m), rng.normal(0, 0.01, m)
trig = np.vstack([np.cos(heading), np.sin(heading), np.cos(gamma), np.sin(gamma)])
kernels.propagate(x, y, heading, gamma, trig, np.array([20.0, 21.0]), np.array([0.01, -0.02]),
                  0.1, np.uint64(99), 5.0, 0.1, 1e-4, True, np.zeros(m), np.zeros(m), 0.0, 0.0,
                  False, np.zeros(m), 1.0, 0.0, 0.0, False)
values = np.full((50, 64), np.nan)
values[:, :60] = np.sin(np.arange(60 * 50) / 17.0).reshape(50, 60) * 100.0
rel = rng.normal(0.0, 100.0, (7, 2))
readings = rng.normal(0.0, 50.0, 7)
out = np.empty(m)
from coopnav.estimation.likelihoods import Gaussian
from coopnav.estimation.offsets import no_offsets
kernels.log_likelihood(Gaussian(), 1.0, x, y, trig[2], trig[3], rel, readings,
                       np.full(7, 0.02), *no_offsets(m, 7), values, 60, 6, 0.0, 0.0, 0.1, 0.1,
                       out)
from coopnav.estimation._normalize import normalize_in_place
state = np.vstack([x, y, heading, gamma, trig])
weights, means = np.empty(m), np.empty(8)
log_w = np.where(np.isfinite(out), out, -np.inf)
figures = normalize_in_place(np.log(rng.uniform(0.1, 1.0, m)), log_w, weights, state, means)
np.save(sys.argv[1], np.concatenate([state.ravel(), out, log_w, weights, means, figures]))
"""


def clean_environment(**given: str) -> dict[str, str]:
    """This process's environment without the variables coopnav sets, plus ``given``."""
    ours = ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY", "NUMBA_CPU_FEATURES", "NUMBA_CPU_NAME",
            "NUMBA_ENABLE_AVX", OWN_FEATURES)
    return {**{k: v for k, v in os.environ.items() if k not in ours}, **given}


def test_importing_coopnav_leaves_the_environment_alone():
    done = subprocess.run([sys.executable, "-c", IMPORT_SCRIPT], env=clean_environment(),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[-2] == "[]"


def test_public_names_are_there_on_first_use():
    import coopnav
    from coopnav.simulation import run_trial

    assert coopnav.run_trial is run_trial
    assert all(getattr(coopnav, name) is not None for name in coopnav.__all__)
    assert set(coopnav.__all__) <= set(dir(coopnav))
    with pytest.raises(AttributeError, match="no attribute 'absent'"):
        _ = coopnav.absent


@pytest.mark.parametrize("given, expected", [
    ({}, SPIN_COUNT),
    ({"GOMP_SPINCOUNT": "0"}, "0"),
    ({"OMP_WAIT_POLICY": "PASSIVE"}, "unset"),
])
def test_spin_count_of_the_command_line(given, expected):
    done = subprocess.run([sys.executable, "-c", CLI_SCRIPT, "avx2"],
                          env=clean_environment(**given), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-2] == expected


def test_avx512_host_gets_512_bit_vectors():
    environ: dict[str, str] = {}
    set_vector_width(environ, lambda: AVX512_HOST)
    assert environ == {"NUMBA_CPU_FEATURES": OWNED, OWN_FEATURES: OWNED}
    assert vector_width(environ) == "512-bit (coopnav)"


def test_host_without_avx512_is_left_to_llvm():
    environ: dict[str, str] = {}
    set_vector_width(environ, lambda: AVX2_HOST)
    assert environ == {}
    assert vector_width(environ) == "LLVM's default"


@pytest.mark.parametrize("given", [
    {"NUMBA_CPU_FEATURES": "+avx2"},
    {"NUMBA_CPU_FEATURES": "+avx2", OWN_FEATURES: OWNED},
    {"NUMBA_CPU_NAME": "generic"},
    {"NUMBA_ENABLE_AVX": "0"},
])
def test_users_target_is_kept(given):
    environ = dict(given)
    set_vector_width(environ, lambda: AVX512_HOST)
    assert environ == given
    assert vector_width(environ) == "user's choice"


def test_inherited_features_follow_this_host():
    # A cluster job inherits its submitter's variables: another host's features must not
    # stay, or numba would compile instructions this CPU lacks.
    environ = {"NUMBA_CPU_FEATURES": OWNED, OWN_FEATURES: OWNED}
    set_vector_width(environ, lambda: AVX2_HOST)
    assert environ == {}
    other = "+sse2,+avx2,+avx512f,+avx512bw"
    environ = {"NUMBA_CPU_FEATURES": OWNED, OWN_FEATURES: OWNED}
    set_vector_width(environ, lambda: other)
    assert environ["NUMBA_CPU_FEATURES"] == f"{other},-prefer-256-bit"


def test_command_line_gives_numba_its_features_before_numba_starts():
    done = subprocess.run([sys.executable, "-c", CLI_SCRIPT, "avx512"],
                          env=clean_environment(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "+sse2,+avx2,+avx512f,-prefer-256-bit"


def test_kernels_and_weights_bit_identical_at_both_vector_widths(tmp_path):
    if "+avx512f" not in llvm_host_features().split(","):
        pytest.skip("this host has no AVX-512: there is one vector width only")
    results = []
    for label, given in (("512", {}), ("256", {"NUMBA_CPU_FEATURES": llvm_host_features()})):
        out = tmp_path / f"{label}.npy"
        env = clean_environment(NUMBA_CACHE_DIR=str(tmp_path / f"cache-{label}"), **given)
        done = subprocess.run([sys.executable, "-c", KERNEL_SCRIPT, str(out)], env=env,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        results.append(np.load(out))
    log_likelihood = results[0][8 * 3001:9 * 3001]
    assert np.isfinite(log_likelihood).sum() > 100 and np.isfinite(results[0][-2:]).all()
    np.testing.assert_array_equal(results[0], results[1])


def _worker_settings() -> tuple[str | None, int]:
    """A worker process's spin count and numba's thread count."""
    import numba

    return os.environ.get("GOMP_SPINCOUNT"), numba.config.NUMBA_NUM_THREADS


@pytest.fixture
def unset_environment(monkeypatch):
    """This process without the variables coopnav sets, as in a program that imported it."""
    for name in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY", "NUMBA_CPU_FEATURES", OWN_FEATURES):
        monkeypatch.delenv(name, raising=False)


def test_pool_workers_start_with_the_settings_and_one_numba_thread(unset_environment):
    with worker_session(Backend(workers=2), tasks=1) as backend:
        assert backend.pool.submit(_worker_settings).result() == (SPIN_COUNT, 1)


def test_dask_workers_start_with_the_settings_and_one_numba_thread(unset_environment):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            worker_session(Backend(scheduler=cluster.scheduler_address)) as backend:
        assert list(backend.client.run(_worker_settings).values()) == [(SPIN_COUNT, 1)]


def test_a_local_cluster_gets_the_settings_and_one_numba_thread(unset_environment):
    expected = {"GOMP_SPINCOUNT": SPIN_COUNT, "NUMBA_NUM_THREADS": "1"}
    if "+avx512f" in llvm_host_features().split(","):
        expected["NUMBA_CPU_FEATURES"] = expected[OWN_FEATURES] = (
            f"{llvm_host_features()},-prefer-256-bit")
    assert worker_environ() == expected
