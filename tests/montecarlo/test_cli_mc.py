"""``coopnav mc`` as a user runs it."""

import json

import pyarrow.parquet as pq

from cli_helpers import assert_user_error, run
from coopnav.provenance import read_history

SHORT = ["--set", "estimator=dead-reckoning", "--set", "scenario.n_uavs=2", "--set",
         "scenario.duration_s=30", "--workers", "1"]


def test_mc_writes_the_table_and_summary_and_resumes(tmp_path):
    out = tmp_path / "batch"
    result = run("mc", "--trials", 2, "--seed", 5, "--out", out, *SHORT)
    assert result.exit_code == 0, result.output
    assert "2 trials run" in result.stdout and "mean_position_error_m" in result.stdout
    assert sorted(p.name for p in out.iterdir()) == [
        "batch.json", "config.toml", "history.jsonl", "parts", "summary.json", "trials.parquet"]
    table = pq.read_table(out / "trials.parquet")
    assert table.column("trial").to_pylist() == [0, 1]
    assert table.column("seed_entropy").to_pylist() == [5, 5]
    assert json.loads((out / "summary.json").read_text())["trials_done"] == 2
    again = run("mc", "--trials", 3, "--seed", 5, "--out", out, *SHORT)
    assert again.exit_code == 0, again.output
    assert "1 trials run, 2 on disk already" in again.stdout
    assert pq.read_table(out / "trials.parquet").column("trial").to_pylist() == [0, 1, 2]
    history = read_history(out)
    assert [entry["ran"] for entry in history] == [2, 1]
    assert history[-1]["command"].startswith("coopnav mc --trials 3 --seed 5 --out ")
    assert all(entry["elapsed_s"] > 0 for entry in history)


def test_mc_refuses_another_config_in_the_same_folder(tmp_path):
    out = tmp_path / "batch"
    assert run("mc", "--trials", 1, "--out", out, *SHORT).exit_code == 0
    result = run("mc", "--trials", 1, "--out", out, *SHORT, "--set", "sensors.sigma_v_mps=0.4")
    assert_user_error(result, str(out), "new folder")


def test_mc_bad_options_are_user_errors(tmp_path):
    out = tmp_path / "batch"
    assert_user_error(run("mc", "--trials", 1, "--out", out, "--cluster", "kube"), "--cluster")
    assert_user_error(run("mc", "--trials", 0, "--out", out, *SHORT), "--trials")
    assert_user_error(run("mc", "--trials", 1, "--out", out, "--workers", 2, "--scheduler",
                          "tcp://127.0.0.1:1"), "--scheduler")
    assert not out.exists()
