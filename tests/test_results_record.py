"""The committed reproduction record (docs/results/record, docs/results.md): its summaries,
tables and report are what coopnav makes of its committed per-trial Parquet files, so a
reader can trust them and re-plot them without re-running. The checks themselves are tried
on a small record written here."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from coopnav.experiments import get_study
from coopnav.experiments._spec import case_folders, run_study
from coopnav.montecarlo import Backend, summarize_table
from coopnav.report import REPORT_MD, build_report, write_report
from coopnav.report._markdown import render_markdown
from coopnav.report._read import study_folders

RECORD = Path(__file__).resolve().parents[1] / "docs" / "results" / "record"
RESULTS_MD = RECORD.parents[1] / "results.md"
#: What a committed case folder holds (its parts are left out: they come back on a rerun).
CASE_FILES = ("batch.json", "config.toml", "trials.parquet")


def _committed() -> list[Path]:
    return study_folders(RECORD) if RECORD.is_dir() else []


def rebuilt(study_folder: Path, out: Path) -> Path:
    """``study_folder``'s cases (their committed files only), summaries made again from the
    trials, and the study's tables written again from them, in ``out``."""
    held = json.loads((study_folder / "study.json").read_text(encoding="utf-8"))
    out.mkdir(parents=True)
    shutil.copy(study_folder / "study.json", out / "study.json")
    for case in held["cases"]:
        if not (study_folder / case / "trials.parquet").is_file():
            continue
        (out / case).mkdir()
        for name in CASE_FILES:
            shutil.copy(study_folder / case / name, out / case / name)
        summary = summarize_table(pq.read_table(out / case / "trials.parquet"))
        (out / case / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    study = get_study(held["study"])
    assert study.report is not None
    study.report(case_folders(study, out), out)
    return out


def assert_record_holds(study_folder: Path, tmp_path: Path) -> None:
    again = rebuilt(study_folder, tmp_path / study_folder.name)
    for case in case_folders(get_study(json.loads(
            (study_folder / "study.json").read_text())["study"]), again):
        assert json.loads((study_folder / case / "summary.json").read_text()) == json.loads(
            (again / case / "summary.json").read_text()), case
    for name in ("table.csv", "table.md"):
        assert (study_folder / name).read_text() == (again / name).read_text(), name


def report_text(folder: Path, prefix: str = "") -> str:
    """The Markdown report of ``folder``, its links with ``prefix``."""
    _, blocks = build_report(folder)
    return render_markdown(blocks, prefix)


@pytest.mark.parametrize("study_folder", _committed(), ids=lambda path: path.name)
def test_the_committed_tables_are_what_the_study_makes_of_the_committed_trials(
        study_folder, tmp_path):
    assert_record_holds(study_folder, tmp_path)


@pytest.mark.skipif(not _committed(), reason="no record committed yet")
def test_results_md_is_what_coopnav_report_makes_of_the_record(monkeypatch):
    """docs/results.md is ``coopnav report docs/results/record --markdown docs/results.md``,
    run from the repository's root."""
    monkeypatch.chdir(RECORD.parents[2])
    assert RESULTS_MD.read_text(encoding="utf-8") == report_text(
        Path("docs/results/record"), "results/record/")


def test_the_checks_catch_a_table_that_is_not_the_trials(tmp_path):
    """A two-case record of short dead-reckoning flights: it passes the checks; a hand edit
    of its table, or a trial row changed under it, does not."""
    record = tmp_path / "record"
    study = get_study("distance-error")
    run_study(study, 2, record / "distance-error", backend=Backend(workers=1), duration_s=20,
              cases=["n3", "n4"], overrides=["estimator=dead-reckoning", "output.bound=false"])
    write_report(record)
    folder = record / "distance-error"
    assert_record_holds(folder, tmp_path / "first")
    assert (record / REPORT_MD).read_text(encoding="utf-8") == report_text(record)

    table = folder / "table.csv"
    table.write_text(table.read_text().replace("0.6", "0.7", 1))
    with pytest.raises(AssertionError, match=r"table\.csv"):
        assert_record_holds(folder, tmp_path / "edited")
    shutil.copy(tmp_path / "first" / "distance-error" / "table.csv", table)
    rows = pq.read_table(folder / "n3" / "trials.parquet")
    changed = rows.set_column(rows.schema.get_field_index("distance_error_measured_m"),
                              "distance_error_measured_m",
                              [[value * 2 for value in rows.column(
                                  "distance_error_measured_m").to_pylist()]])
    pq.write_table(changed, folder / "n3" / "trials.parquet")
    with pytest.raises(AssertionError):
        assert_record_holds(folder, tmp_path / "changed")
