"""A batch killed with SIGKILL leaves whole parts and time series only, and a rerun completes
it to the same numbers as a batch that was never interrupted."""

import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import xarray as xr

from coopnav.config import resolve_config
from coopnav.montecarlo import Backend, run_batch

TRIALS = 20
SEED = 7
#: Dead reckoning of two UAVs for 120 s: about a tenth of a second per trial.
SETTINGS = ["estimator=dead-reckoning", "scenario.n_uavs=2", "scenario.duration_s=120",
            "output.bound=false"]
#: Parts to wait for before the kill: the batch is under way, far from its end.
PARTS_BEFORE_KILL = 2
#: Seconds to wait for them: worker start-up included, on a slow, busy machine.
START_TIMEOUT_S = 180.0


def _mc_command(out):
    overrides = [arg for setting in SETTINGS for arg in ("--set", setting)]
    return [sys.executable, "-c", "from coopnav.cli import app; app()", "mc", "--trials",
            str(TRIALS), "--seed", str(SEED), "--workers", "2", "--out", str(out), "--timeseries",
            *overrides]


def _rows_without_timing(folder):
    rows = pq.read_table(folder / "trials.parquet").to_pylist()
    for row in rows:
        row.pop("wall_time_s")
    return rows


def _kill_when_under_way(out):
    """Start the batch in its own process group and SIGKILL the group (the pool's workers
    included) once some parts exist; return the part count seen just before the kill."""
    log = out.parent / f"{out.name}.log"
    with log.open("wb") as stderr:
        proc = subprocess.Popen(_mc_command(out), stdout=subprocess.DEVNULL, stderr=stderr,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while (parts := len(list((out / "parts").glob("trial-*.parquet")))) < PARTS_BEFORE_KILL:
            assert proc.poll() is None, f"the batch ended before the kill: {log.read_text()}"
            assert time.monotonic() < deadline, "no parts appeared in time"
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    return parts


def test_a_killed_batch_resumes_to_the_uninterrupted_result(tmp_path):
    out = tmp_path / "killed"
    seen = _kill_when_under_way(out)
    parts = sorted((out / "parts").glob("trial-*.parquet"))
    assert seen <= len(parts) < TRIALS
    finished = set()
    for path in parts:
        (trial,) = pq.read_table(path).column("trial").to_pylist()
        assert path.name == f"trial-{trial:06d}.parquet"
        finished.add(trial)
    for folder in ("parts", "timeseries"):
        whole = {path.name for path in (out / folder).glob("trial-*")}
        leftovers = {path.name for path in (out / folder).iterdir()} - whole
        assert all(name.startswith(".trial-") and ".tmp" in name for name in leftovers)
    for path in (out / "timeseries").glob("trial-*.nc"):
        assert xr.load_dataset(path).sizes["uav"] == 2
    unfinished = min(set(range(TRIALS)) - finished)
    cut_short = out / "parts" / f".trial-{unfinished:06d}.parquet.x1y2z3.tmp.parquet"
    cut_short.write_bytes(parts[0].read_bytes()[:100])

    done = subprocess.run(_mc_command(out), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"{TRIALS - len(parts)} trials run, {len(parts)} on disk already" in done.stdout
    names = [f"trial-{trial:06d}" for trial in range(TRIALS)]
    assert sorted(p.name for p in (out / "parts").iterdir()) == [f"{n}.parquet" for n in names]
    assert sorted(p.name for p in (out / "timeseries").iterdir()) == [f"{n}.nc" for n in names]
    resumed = _rows_without_timing(out)
    assert [row["trial"] for row in resumed] == list(range(TRIALS))

    config = resolve_config(None, "demo", SETTINGS)
    run_batch(config, TRIALS, tmp_path / "once", seed=SEED, backend=Backend(workers=1))
    assert resumed == _rows_without_timing(tmp_path / "once")


def test_trials_parquet_is_rebuilt_from_the_parts_on_resume(dead_reckoning, tmp_path):
    serial = Backend(workers=1)
    run_batch(dead_reckoning, 3, tmp_path, seed=2, backend=serial)
    expected = _rows_without_timing(tmp_path)
    summary = (tmp_path / "summary.json").read_text()
    (tmp_path / "trials.parquet").write_bytes(b"cut short by a kill")
    (tmp_path / "summary.json").write_text("{")
    stale = tmp_path / ".trials.parquet.a1b2c3.tmp.parquet"
    stale.write_bytes(b"PAR1")
    again = run_batch(dead_reckoning, 3, tmp_path, seed=2, backend=serial)
    assert (again.ran, again.skipped) == (0, 3)
    assert _rows_without_timing(tmp_path) == expected
    assert (tmp_path / "summary.json").read_text() == summary
    assert not stale.exists()
