"""A tiny study end to end on a real Dask LocalCluster, then its report.

Slow (its workers start and compile for half a minute): the default run keeps its parts, the
study and its resume from the command line in this process (tests/experiments/test_reproduce.py),
a study's report (tests/test_report.py) and trials on a LocalCluster equal to a pool's
(tests/montecarlo/test_seeds.py).
"""

import csv
import json
from pathlib import Path

import pytest

from cli_helpers import assert_user_error, run
from coopnav.provenance import read_history

pytest.importorskip("distributed")


@pytest.mark.slow
def test_tiny_group_size_study_on_a_local_cluster_and_its_report(tmp_path: Path) -> None:
    out = tmp_path / "study"
    args = ("reproduce", "group-size", "--trials", 2, "--duration", 120, "--particles", 200,
            "--set", 'filter.mode="tracked"', "--case", "n1", "--case", "n4",
            "--cluster", "local", "--workers", 2, "--out", out)
    result = run(*args)
    assert result.exit_code == 0, result.output
    assert "4 trials run; 4 done, 0 failed" in result.stdout
    with (out / "table.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["n_uavs"], r["trials"]) for r in rows] == [("1", "2"), ("4", "2")]
    for row in rows:
        summary = json.loads((out / f"n{row['n_uavs']}" / "summary.json").read_text())
        assert float(row["mean_m"]) == summary["metrics"]["mean_position_error_m"]["mean"]
    for name in ("cdf_even.png", "cdf_even.svg", "cdf_odd.png", "cdf_odd.svg"):
        assert (out / name).stat().st_size > 0
    (entry,) = read_history(out)
    assert "dask LocalCluster, 2 workers" in entry["backend"]
    assert entry["command"].startswith("coopnav reproduce group-size --trials 2")

    again = run(*args)
    assert again.exit_code == 0, again.output
    assert "0 trials run; 4 done" in again.stdout

    report = run("report", out)
    assert report.exit_code == 0, report.output
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and rows[1]["mean_m"][:6] in html
    assert "coopnav reproduce group-size --trials 2" in html


def test_case_is_refused_with_all(tmp_path: Path) -> None:
    result = run("reproduce", "all", "--case", "n1", "--out", tmp_path)
    assert_user_error(result, "--case", "all")
