"""The ``faults`` study: its cases, its table against the baseline and its CDF figure."""

import csv
from pathlib import Path

import pytest

from coopnav.config import Config, resolve_config
from coopnav.experiments import STUDIES, run_study
from coopnav.experiments import faults as fa
from coopnav.experiments._spec import BASE_PRESET, case_overrides
from coopnav.montecarlo import Backend

DURATION_S = 20.0
PARTICLES = 50
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _config(label: str) -> Config:
    return resolve_config(None, BASE_PRESET, case_overrides(dict(fa.fault_cases())[label]))


def _changed(config: Config, baseline: Config) -> set[str]:
    """Top-level sections (and filter/map keys) where ``config`` differs from ``baseline``."""
    new, old = config.model_dump(), baseline.model_dump()
    changed = set()
    for section, value in new.items():
        if isinstance(value, dict):
            changed |= {f"{section}.{k}" for k in value if value[k] != old[section][k]}
        elif value != old[section]:
            changed.add(section)
    return changed


def test_every_fault_has_a_case_and_the_robust_variants_change_only_the_filter() -> None:
    labels = STUDIES["faults"].case_labels()
    assert labels[0] == fa.BASELINE and len(labels) == len(set(labels))
    baseline = _config(fa.BASELINE)
    assert baseline.scenario.n_uavs == fa.N_UAVS and baseline.estimator == "cooperative"
    assert baseline.faults == Config().faults
    for fault in fa.FAULTS:
        config = _config(fault.label)
        assert _changed(config, baseline), fault.label
        assert not {key for key in _changed(config, baseline) if key.startswith("filter.")}
        for suffix, _ in fault.robust:
            robust = _config(f"{fault.label}-{suffix}")
            assert {key.split(".")[0] for key in _changed(robust, config)} == {"filter"}
    assert _config("mag-outliers-student-t").filter.likelihood == "student-t"
    assert _config("map-error-student-t").filter.likelihood == "student-t"
    assert _config("range-outliers-gated").filter.range_gate_probability == 0.999


def test_faults_study_tables_the_cases_against_the_baseline(tmp_path: Path) -> None:
    labels = ["baseline", "mag-outliers", "mag-outliers-student-t", "range-outliers-gated",
              "link-outage", "map-altitude-student-t"]
    result = run_study(STUDIES["faults"], 1, tmp_path, 0, Backend(workers=1), cases=labels,
                       duration_s=DURATION_S, particles=PARTICLES)
    with (tmp_path / "table.csv").open(newline="") as handle:
        rows = {row["case"]: row for row in csv.DictReader(handle)}
    assert list(rows) == [label for label in STUDIES["faults"].case_labels() if label in labels]
    base = result.summaries["baseline"]["metrics"]["mean_position_error_m"]["mean"]
    assert float(rows["baseline"]["ratio_to_baseline"]) == pytest.approx(1.0)
    for label in labels:
        row = rows[label]
        mean = result.summaries[label]["metrics"]["mean_position_error_m"]["mean"]
        assert int(row["trials"]) == 1 and float(row["mean_m"]) == mean
        assert float(row["ratio_to_baseline"]) == pytest.approx(mean / base, rel=1e-12)
    assert rows["mag-outliers-student-t"]["estimator"] == "filter.likelihood=student-t"
    assert rows["baseline"]["fault"] == "none"
    assert float(rows["baseline"]["rejected_ranges"]) == 0
    markdown = (tmp_path / "table.md").read_text()
    assert "Faults" in markdown and "mag-outliers-student-t" in markdown
    assert (tmp_path / "cdf.png").read_bytes().startswith(PNG_SIGNATURE)
    assert (tmp_path / "cdf.svg").read_text().lstrip().startswith("<?xml")
