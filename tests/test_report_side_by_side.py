"""Studies flown in several folders, side by side: the paired differences and their Monte
Carlo error against values computed here, the reference's choice, failed trials, and the
section on a real record."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy.stats import t

from coopnav.errors import CoopnavError
from coopnav.experiments import get_study
from coopnav.experiments._spec import run_study
from coopnav.montecarlo import Backend
from coopnav.report import REPORT_MD, write_report
from coopnav.report._blocks import Bullets, Heading, Table
from coopnav.report._side_by_side import side_by_side_blocks


def _study(folder: Path, overrides: list[str], cases: dict[str, dict[int, float | None]],
           seed: int = 0, name: str = "group-size") -> Path:
    """A study folder holding only what the section reads: study.json and each case's
    trials (a None value: a failed trial)."""
    folder.mkdir(parents=True)
    (folder / "study.json").write_text(json.dumps(
        {"study": name, "seed": seed, "overrides": overrides, "cases": list(cases)}))
    for label, values in cases.items():
        (folder / label).mkdir()
        pq.write_table(pa.table({
            "trial": list(values),
            "error": [None if v is not None else "ValueError: x" for v in values.values()],
            "mean_position_error_m": list(values.values())}), folder / label / "trials.parquet")
    return folder


def _table(blocks) -> dict[tuple[str, str], list[str]]:
    (table,) = [block for block in blocks if isinstance(block, Table)]
    return {(row[0], row[1]): row[2:] for row in table.rows}


def test_the_difference_is_paired_trial_by_trial(tmp_path):
    paper = {0: 10.0, 1: 12.0, 2: 14.0, 3: 11.0, 4: 30.0}
    other = {0: 9.0, 1: 11.5, 2: 12.5, 3: 10.0}
    a = _study(tmp_path / "a", ["filter.mode=tracked"], {"n4": paper})
    b = _study(tmp_path / "b", ["filter.mode=tracked", "filter.ekf_noise=consistent"],
               {"n4": other})
    rows = _table(side_by_side_blocks([b, a], 2))
    assert rows["n4", "a"] == ["5", "15.4", "reference", "", "", ""]
    differences = [other[t] - paper[t] for t in range(4)]
    error = t.ppf(0.975, 3) * statistics.stdev(differences) / math.sqrt(4)
    trials, mean, paired, difference, twice, beyond = rows["n4", "b"]
    assert (trials, paired) == ("4", "4")
    assert float(mean) == pytest.approx(statistics.fmean(other.values()), rel=1e-5)
    assert float(difference) == pytest.approx(statistics.fmean(differences), rel=1e-5)
    assert float(twice) == pytest.approx(error, rel=1e-5)
    assert beyond == ("yes" if abs(statistics.fmean(differences)) > error else "no") == "yes"


def test_the_reference_has_the_fewest_overrides_then_the_most_trials(tmp_path):
    many = _study(tmp_path / "many", ["a=1", "b=2"], {"n1": {0: 1.0, 1: 2.0, 2: 3.0}})
    few = _study(tmp_path / "few", ["a=1"], {"n1": {0: 1.0}})
    fuller = _study(tmp_path / "fuller", ["b=1"], {"n1": {0: 1.0, 1: 1.0}})
    blocks = side_by_side_blocks([many, few, fuller], 2)
    (bullets,) = [block for block in blocks if isinstance(block, Bullets)]
    assert bullets.items[0] == "fuller/: b=1 (reference)"
    rows = _table(blocks)
    assert rows["n1", "few"][2:4] == ["1", "0"]
    assert rows["n1", "few"][4:] == ["n/a", "n/a"]  # one pair: no spread


def test_failed_trials_are_left_out_and_other_studies_or_seeds_not_paired(tmp_path):
    a = _study(tmp_path / "a", [], {"n4": {0: 10.0, 1: 11.0, 2: 12.0}})
    b = _study(tmp_path / "b", ["x=1"], {"n4": {0: 9.0, 1: None, 2: 10.0}, "n8": {0: 5.0}})
    other_seed = _study(tmp_path / "c", ["y=1"], {"n4": {0: 1.0}}, seed=1)
    other_study = _study(tmp_path / "d", [], {"n4": {0: 1.0}}, name="schedule")
    blocks = side_by_side_blocks([a, b, other_seed, other_study], 2)
    headings = [block.text for block in blocks if isinstance(block, Heading)]
    assert headings == ["Side by side", "Study group-size, seed 0: 2 folders"]
    rows = _table(blocks)
    # Two pairs: the t quantile with one degree of freedom, 12.7 standard errors.
    assert rows["n4", "b"][:4] == ["2", "9.5", "2", "-1.5"]
    assert float(rows["n4", "b"][4]) == pytest.approx(t.ppf(0.975, 1) * 0.5, rel=1e-5)
    assert rows["n4", "b"][5] == "no"
    assert rows["n8", "b"][2:] == ["0", "n/a", "n/a", "n/a"]
    assert side_by_side_blocks([other_seed, other_study], 2) == []


def test_a_damaged_table_is_one_clear_error(tmp_path):
    a = _study(tmp_path / "a", [], {"n4": {0: 1.0}})
    b = _study(tmp_path / "b", ["x=1"], {"n4": {0: 1.0}})
    (b / "n4" / "trials.parquet").write_bytes(b"not parquet")
    with pytest.raises(CoopnavError, match=r"b/n4/trials\.parquet: not a readable Parquet"):
        side_by_side_blocks([a, b], 2)


def test_a_record_of_one_study_flown_twice_shows_them_side_by_side(tmp_path):
    record = tmp_path / "record"
    study = get_study("distance-error")
    common = ["estimator=dead-reckoning", "output.bound=false"]
    for name, extra in (("slow", []), ("noisy", ["sensors.sigma_v_mps=3.0"])):
        run_study(study, 3, record / name, backend=Backend(workers=1), duration_s=20,
                  cases=["n3"], overrides=[*common, *extra])
    write_report(record)
    markdown = (record / REPORT_MD).read_text(encoding="utf-8")
    assert markdown.index("## Side by side") < markdown.index("## Study distance-error")
    assert "- slow/: estimator=dead-reckoning, output.bound=false (reference)" in markdown
    line = next(row for row in markdown.splitlines() if row.startswith("| n3 | noisy |"))
    assert line.split(" | ")[4] == "3"  # paired over the three trials both hold
