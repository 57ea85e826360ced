"""The paper's studies: registry, tables next to the paper's figures, resuming, CLI errors."""

import csv
from pathlib import Path

import pytest

from cli_helpers import assert_user_error, run
from coopnav.errors import CoopnavError
from coopnav.experiments import STUDIES, Study, run_study
from coopnav.experiments import distance_error as de
from coopnav.experiments import group_size as gs
from coopnav.experiments._spec import size_label
from coopnav.montecarlo import Backend

DURATION_S = 30.0
PARTICLES = 100
SIZES = [size_label(n) for n in (1, 3)]


def test_list_names_every_study_and_all() -> None:
    result = run("reproduce", "--list")
    assert result.exit_code == 0, result.output
    names = ("group-size", "distance-error", "sensitivity-velocity", "sensitivity-yaw-rate",
             "sensitivity-magnetic", "map-resolution", "schedule", "faults")
    assert set(STUDIES) == set(names)
    for name in names:
        assert name in result.stdout
        assert STUDIES[name].description in result.stdout
    assert "\nall " in result.stdout


def test_cases_cover_the_paper_sizes() -> None:
    assert STUDIES["group-size"].case_labels() == [f"n{n}" for n in (1, 3, 4, 7, 8, 15, 16)]
    assert STUDIES["distance-error"].case_labels() == [f"n{n}" for n in (3, 4, 7, 8, 15, 16)]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_group_size_table_and_resume(tmp_path: Path) -> None:
    study = STUDIES["group-size"]
    first = run_study(study, 2, tmp_path, 0, Backend(workers=1), cases=SIZES,
                      duration_s=DURATION_S, particles=PARTICLES)
    assert first.ran == 4
    # Both sizes are odd: no even-N CDF.
    assert {p.name for p in first.written} == {"table.md", "table.csv", "cdf_odd.png",
                                               "cdf_odd.svg"}
    rows = _rows(tmp_path / "table.csv")
    assert [int(r["n_uavs"]) for r in rows] == [1, 3]
    for row in rows:
        n = int(row["n_uavs"])
        metrics = first.summaries[size_label(n)]["metrics"]
        assert float(row["mean_m"]) == metrics["mean_position_error_m"]["mean"]
        assert float(row["std_m"]) == metrics["mean_position_error_m"]["std"]
        assert float(row["dr_mean_m"]) == metrics["dr_mean_position_error_m"]["mean"]
        assert float(row["paper_mean_m"]) == gs.PAPER_MEAN_M[n]
        assert float(row["paper_std_m"]) == gs.PAPER_STD_M[n]
        assert float(row["paper_dr_mean_m"]) == gs.PAPER_DR_MEAN_M
        assert float(row["paper_dr_std_m"]) == gs.PAPER_DR_STD_M
        assert int(row["trials"]) == 2
    markdown = (tmp_path / "table.md").read_text()
    assert "| n_uavs |" in markdown and "paper_mean_m" in markdown
    assert "| 3 | 2 |" in markdown and "59.400" in markdown
    assert (tmp_path / "n1" / "trials.parquet").is_file()

    again = run_study(study, 2, tmp_path, 0, Backend(workers=1), cases=SIZES,
                      duration_s=DURATION_S, particles=PARTICLES)
    assert again.ran == 0
    assert again.summaries == first.summaries


def test_distance_error_table_marks_missing_paper_values(tmp_path: Path) -> None:
    study = STUDIES["distance-error"]
    result = run_study(study, 1, tmp_path, 0, Backend(workers=1),
                       cases=[size_label(3), size_label(7)], duration_s=DURATION_S,
                       particles=PARTICLES)
    rows = _rows(tmp_path / "table.csv")
    assert [int(r["n_uavs"]) for r in rows] == [3, 7]
    assert rows[0]["paper_unmeasured_m"] == ""
    assert float(rows[1]["paper_unmeasured_m"]) == de.PAPER_UNMEASURED_M[7]
    measured = result.summaries[size_label(3)]["metrics"]["distance_error_measured_m"]["mean"]
    assert float(rows[0]["measured_m"]) == measured
    assert "n/a" in (tmp_path / "table.md").read_text()


def test_cli_reproduce_runs_and_resumes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(STUDIES, "tiny", Study(
        "tiny", "one size", STUDIES["group-size"].cases[:1], gs.report))
    args = ("reproduce", "tiny", "--trials", 1, "--duration", 30, "--particles", 100,
            "--workers", 1, "--out", tmp_path)
    result = run(*args)
    assert result.exit_code == 0, result.output
    assert "1 trials run" in result.stdout
    assert (tmp_path / "table.md").is_file()
    result = run(*args)
    assert result.exit_code == 0, result.output
    assert "0 trials run" in result.stdout


def test_unknown_study_is_a_user_error(tmp_path: Path) -> None:
    result = run("reproduce", "no-such-study", "--out", tmp_path)
    assert_user_error(result, "no-such-study", "group-size", "distance-error")


def test_unknown_case_is_refused(tmp_path: Path) -> None:
    with pytest.raises(CoopnavError, match="n2"):
        run_study(STUDIES["group-size"], 1, tmp_path, cases=["n2"])
