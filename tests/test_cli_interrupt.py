"""A batch stopped by Ctrl-C (SIGINT) or SIGTERM keeps and summarizes its finished trials,
says how to resume, records the interruption, exits 128 + the signal, and the command it
prints completes it to the numbers of a batch never interrupted."""

import json
import os
import shlex
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

import coopnav.montecarlo
import coopnav.montecarlo._trial
from cli_helpers import run
from coopnav.cli._progress import interruptible
from coopnav.config import resolve_config
from coopnav.experiments import STUDIES, Study
from coopnav.experiments import group_size as gs
from coopnav.montecarlo import Backend, BatchProgress, run_batch
from coopnav.montecarlo._engine import BatchInterrupted
from coopnav.provenance import read_history

TRIALS = 24
SEED = 11
#: Dead reckoning of two UAVs for 120 s without the bound: well under a second a trial.
SETTINGS = ["estimator=dead-reckoning", "scenario.n_uavs=2", "scenario.duration_s=120",
            "output.bound=false"]
#: Parts to wait for before the signal: the batch is under way, far from its end.
PARTS_BEFORE_SIGNAL = 2
#: Seconds to wait for them: worker start-up included, on a slow, busy machine.
START_TIMEOUT_S = 180.0
PYTHON_COOPNAV = [sys.executable, "-c", "from coopnav.cli import app; app()"]


#: The process pool, and a local Dask cluster, of two workers.
POOL = ("--workers", "2")
LOCAL_CLUSTER = ("--cluster", "local", "--workers", "2")


def _mc_args(out, backend=POOL):
    overrides = [arg for setting in SETTINGS for arg in ("--set", setting)]
    return ["mc", "--trials", str(TRIALS), "--seed", str(SEED), *backend, "--out", str(out),
            *overrides]


def _rows_without_timing(folder):
    rows = pq.read_table(folder / "trials.parquet").to_pylist()
    for row in rows:
        row.pop("wall_time_s")
    return rows


def _parts(out):
    return sorted((out / "parts").glob("trial-*.parquet"))


def _stop_when_under_way(out, signum, whole_group, backend):
    """Start the batch in its own process group; once some parts exist, send ``signum`` to
    the group (as a terminal's Ctrl-C does) or to the batch's process alone (as ``kill``)."""
    proc = subprocess.Popen([*PYTHON_COOPNAV, *_mc_args(out, backend)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while len(_parts(out)) < PARTS_BEFORE_SIGNAL:
            assert proc.poll() is None, f"the batch ended before the signal: {proc.stderr}"
            assert time.monotonic() < deadline, "no parts appeared in time"
            time.sleep(0.01)
        if whole_group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, stdout, stderr


@pytest.mark.parametrize(("signum", "whole_group", "status", "backend"), [
    (signal.SIGINT, True, 130, POOL), (signal.SIGTERM, False, 143, POOL),
    (signal.SIGINT, True, 130, LOCAL_CLUSTER)])
def test_a_stopped_batch_keeps_its_trials_and_says_how_to_resume(tmp_path, signum,
                                                                 whole_group, status, backend):
    out = tmp_path / "stopped"
    code, _, stderr = _stop_when_under_way(out, signum, whole_group, backend)
    assert code == status, stderr
    # One line: no worker's traceback, no warning of the tasks the stop cancelled.
    assert "Traceback" not in stderr and "WARNING" not in stderr
    (line,) = [line for line in stderr.splitlines() if "stopped by" in line]
    name = signal.Signals(signum).name
    assert f"stopped by {name}" in line and "resume with: coopnav mc " in line

    finished = [int(path.stem.removeprefix("trial-")) for path in _parts(out)]
    assert PARTS_BEFORE_SIGNAL <= len(finished) < TRIALS
    assert f"{len(finished)} trials on disk in {out}/" in line
    table = pq.read_table(out / "trials.parquet")
    assert table.column("trial").to_pylist() == finished
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials_done"] + summary["trials_failed"] == len(finished)
    (entry,) = read_history(out)
    assert entry["interrupted"] == name and entry["ran"] == len(finished)

    resume = shlex.split(line.split("resume with: ", 1)[1])
    assert resume == ["coopnav", *_mc_args(out, backend)]
    if signum != signal.SIGINT or backend != POOL:
        return
    done = subprocess.run([*PYTHON_COOPNAV, *resume[1:]], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"{TRIALS - len(finished)} trials run, {len(finished)} on disk already" in done.stdout
    assert [e.get("interrupted") for e in read_history(out)] == [name, None]
    config = resolve_config(None, "demo", SETTINGS)
    run_batch(config, TRIALS, tmp_path / "once", seed=SEED, backend=Backend(workers=1))
    assert _rows_without_timing(out) == _rows_without_timing(tmp_path / "once")


def test_an_interrupted_batch_consolidates_what_finished(tmp_path):
    dead_reckoning = resolve_config(None, "demo", SETTINGS)

    def interrupt_after_two(state: BatchProgress) -> None:
        if state.done == 2:
            raise KeyboardInterrupt

    with pytest.raises(BatchInterrupted) as stopped:
        run_batch(dead_reckoning, 5, tmp_path, seed=3, backend=Backend(workers=1),
                  progress=interrupt_after_two)
    result = stopped.value.result
    assert (result.ran, result.skipped, result.on_disk) == (2, 0, 2)
    assert pq.read_table(tmp_path / "trials.parquet").column("trial").to_pylist() == [0, 1]
    assert json.loads((tmp_path / "summary.json").read_text()) == result.summary
    again = run_batch(dead_reckoning, 5, tmp_path, seed=3, backend=Backend(workers=1))
    assert (again.ran, again.skipped) == (3, 2)


def test_an_interrupt_inside_compiled_code_stops_the_batch_and_fails_no_trial(tmp_path,
                                                                            monkeypatch):
    """numba turns a KeyboardInterrupt raised in a compiled function into a SystemError
    caused by it: a batch flying its trials in this process stops, records no failure."""
    dead_reckoning = resolve_config(None, "demo", SETTINGS)
    flown = coopnav.montecarlo._trial.run_trial
    calls = []

    def interrupted_in_numba(config, seed, navigation_map):
        calls.append(seed)
        if len(calls) == 3:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as err:
                raise SystemError("CPUDispatcher(<function f>) returned a result with an "
                                  "exception set") from err
        return flown(config, seed, navigation_map)

    monkeypatch.setattr(coopnav.montecarlo._trial, "run_trial", interrupted_in_numba)
    with pytest.raises(BatchInterrupted) as stopped:
        run_batch(dead_reckoning, 5, tmp_path, seed=3, backend=Backend(workers=1))
    assert (stopped.value.result.ran, stopped.value.result.summary["trials_failed"]) == (2, 0)
    assert pq.read_table(tmp_path / "trials.parquet").column("trial").to_pylist() == [0, 1]


def test_sigterm_reads_as_an_interrupt_only_inside():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), interruptible() as caught:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert (caught.name, caught.exit_code) == ("SIGTERM", 143)
    assert signal.getsignal(signal.SIGTERM) is before
    with interruptible() as quiet:
        pass
    assert (quiet.name, quiet.exit_code) == ("SIGINT", 130)


def test_a_stopped_study_keeps_its_cases_and_says_how_to_resume(tmp_path, monkeypatch):
    monkeypatch.setitem(STUDIES, "tiny", Study(
        "tiny", "one size", STUDIES["group-size"].cases[:1], gs.report))
    flown = coopnav.montecarlo.run_batch

    def stopped_after_one(config, trials, out, seed, backend, progress, **options):
        def report(state):
            progress(state)
            if state.done == 1:
                os.kill(os.getpid(), signal.SIGTERM)

        return flown(config, trials, out, seed, backend, report, **options)

    args = ("reproduce", "tiny", "--trials", 3, "--duration", 30, "--workers", 1,
            "--set", "estimator=dead-reckoning", "--out", tmp_path)
    monkeypatch.setattr(coopnav.montecarlo, "run_batch", stopped_after_one)
    result = run(*args)
    assert result.exit_code == 143, result.output
    (case,) = [path for path in tmp_path.iterdir() if (path / "batch.json").is_file()]
    assert f"stopped by SIGTERM: 1 trials on disk in {case}/" in result.stderr
    assert "resume with: coopnav reproduce tiny --trials 3 " in result.stderr
    assert json.loads((case / "summary.json").read_text())["trials_done"] == 1
    (entry,) = read_history(tmp_path)
    assert entry["interrupted"] == "SIGTERM" and entry["case"] == str(case)

    monkeypatch.setattr(coopnav.montecarlo, "run_batch", flown)
    result = run(*args)
    assert result.exit_code == 0, result.output
    assert "2 trials run; 3 done" in result.stdout


def test_a_stopped_run_says_nothing_was_written_and_how_to_rerun(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([*PYTHON_COOPNAV, "run", "--out", str(out), "--set",
                             "scenario.duration_s=3600"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        # The first progress line comes when the flight's step count is known.
        assert proc.stderr is not None
        first = proc.stderr.readline()
        assert "flying (steps)" in first, first
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "Aborted" not in stderr
    (line,) = [line for line in stderr.splitlines() if "stopped by" in line]
    assert f"stopped by SIGINT during the flight: nothing written to {out}" in line
    assert shlex.split(line.split("rerun with: ", 1)[1])[1:] == [
        "run", "--out", str(out), "--set", "scenario.duration_s=3600"]
    assert not out.exists()
