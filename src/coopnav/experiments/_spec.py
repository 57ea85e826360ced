"""The study framework: a named set of Monte Carlo cases, each a batch of its own folder.

A :class:`Study` is a list of cases, each a label and ``--set`` overrides on the ``paper``
preset. :func:`run_study` flies every case with :func:`coopnav.montecarlo.run_batch` into
``out_dir/<case label>/`` (so a rerun resumes each case like ``coopnav mc``) and then lets the
study write its tables next to the paper's figures.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
from numpy.typing import NDArray

from coopnav.atomic import write_text
from coopnav.errors import CoopnavError
from coopnav.montecarlo import Backend, BatchProgress, BatchResult

#: Preset every study starts from.
BASE_PRESET = "paper"
#: The per-trial metric the studies report: the tracked UAV's error averaged over the flight.
ERROR_METRIC = "mean_position_error_m"
#: The per-trial accuracy bound reported next to it (the group's posterior Cramer-Rao bound
#: of the tracked UAV, averaged over the flight like the error).
BOUND_METRIC = "crlb_drms_m"

#: What a study folder holds besides its cases: the study and the options it ran with.
STUDY_FILE = "study.json"

Case = tuple[str, list[str]]
#: Writes a study's tables and figures into the study folder from its case folders (case label
#: to batch folder, the cases on disk only, in study order); returns the paths written.
Report = Callable[[dict[str, Path], Path], list[Path]]


@dataclass(frozen=True)
class Study:
    """A named set of cases: ``(case label, list of KEY=VALUE overrides)``."""

    name: str
    description: str
    cases: list[Case]
    report: Report | None = None

    def case_labels(self) -> list[str]:
        """The labels of the cases, in order."""
        return [label for label, _ in self.cases]


@dataclass
class StudyResult:
    """The batches of a study's cases and the report files written."""

    folder: Path
    batches: dict[str, BatchResult]
    written: list[Path] = field(default_factory=list)

    @property
    def summaries(self) -> dict[str, dict[str, Any]]:
        """``summary.json`` of each case, by case label."""
        return {label: batch.summary for label, batch in self.batches.items()}

    @property
    def ran(self) -> int:
        """Trials flown by this call over all cases (0: everything was on disk already)."""
        return sum(batch.ran for batch in self.batches.values())


#: The name that runs every study.
ALL = "all"
#: Every study, by name (filled by the study modules of this package).
STUDIES: dict[str, Study] = {}


def register(study: Study) -> Study:
    """Add ``study`` to :data:`STUDIES`."""
    if study.name in STUDIES or study.name == ALL:
        raise ValueError(f"study name {study.name!r} is taken")
    STUDIES[study.name] = study
    return study


def get_study(name: str) -> Study:
    """The study called ``name``; a :class:`CoopnavError` naming the known ones otherwise."""
    if name not in STUDIES:
        raise CoopnavError(f"study {name!r} unknown; studies: {', '.join(STUDIES)}")
    return STUDIES[name]


def case_overrides(overrides: Sequence[str], duration_s: float | None = None,
                   particles: int | None = None, common: Sequence[str] = ()) -> list[str]:
    """The study-wide ``common`` overrides, then the case's (they win), then the study-wide
    duration and particle count, if given."""
    extra = []
    if duration_s is not None:
        extra.append(f"scenario.duration_s={float(duration_s)!r}")
    if particles is not None:
        extra.append(f"filter.particles={int(particles)}")
    return [*common, *overrides, *extra]


def run_study(study: Study, trials: int, out_dir: Path, seed: int = 0,
              backend: Backend | None = None, duration_s: float | None = None,
              particles: int | None = None,
              progress: Callable[[str, BatchProgress], None] | None = None,
              cases: Sequence[str] | None = None,
              overrides: Sequence[str] = ()) -> StudyResult:
    """Fly ``trials`` trials of every case of ``study`` into ``out_dir/<case label>/`` and
    write the study's report into ``out_dir``.

    ``cases`` restricts the run to those case labels (all by default); ``overrides`` are
    ``KEY=VALUE`` settings applied to every case before its own; ``progress`` is called with the
    case label and the batch's :class:`BatchProgress`.

    Raises
    ------
    CoopnavError
        An unknown case label, a bad config, or a folder holding another batch.
    """
    from coopnav.config import resolve_config
    from coopnav.montecarlo import run_batch, worker_session

    labels = study.case_labels()
    chosen = labels if cases is None else list(cases)
    unknown = [label for label in chosen if label not in labels]
    if unknown:
        raise CoopnavError(f"study {study.name}: case {unknown[0]!r} unknown; cases: "
                           f"{', '.join(labels)}")
    _open_study_folder(study, out_dir, {"seed": seed, "trials": trials,
                                        "duration_s": duration_s, "particles": particles,
                                        "overrides": list(overrides)})
    batches: dict[str, BatchResult] = {}
    with worker_session(backend or Backend()) as session:
        for label, case_sets in study.cases:
            if label not in chosen:
                continue
            config = resolve_config(None, BASE_PRESET,
                                    case_overrides(case_sets, duration_s, particles, overrides))
            report = None if progress is None else _case_progress(progress, label)
            batches[label] = run_batch(config, trials, out_dir / label, seed, session, report)
    result = StudyResult(out_dir, batches)
    if study.report is not None:
        result.written = study.report(case_folders(study, out_dir), out_dir)
    return result


def _open_study_folder(study: Study, out_dir: Path, options: dict[str, Any]) -> None:
    """Create ``out_dir`` with its ``study.json``, or check that it holds ``study``."""
    if out_dir.exists() and not out_dir.is_dir():
        raise CoopnavError(f"--out {out_dir}: exists and is not a folder")
    path = out_dir / STUDY_FILE
    if path.is_file():
        held = json.loads(path.read_text(encoding="utf-8")).get("study")
        if held != study.name:
            raise CoopnavError(f"--out {out_dir}: holds the study {held!r}, not "
                               f"{study.name!r}; use another folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {"study": study.name, "description": study.description, **options,
              "cases": study.case_labels()}
    write_text(path, json.dumps(record, indent=2) + "\n")


def case_folders(study: Study, out_dir: Path) -> dict[str, Path]:
    """The batch folder of every case of ``study`` that has a summary in ``out_dir``."""
    return {label: out_dir / label for label in study.case_labels()
            if (out_dir / label / "summary.json").is_file()}


def read_summary(folder: Path) -> dict[str, Any]:
    """``summary.json`` of a batch folder."""
    summary: dict[str, Any] = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    return summary


def metric_values(folder: Path, metric: str) -> NDArray[np.float64]:
    """Per-trial values of ``metric`` in a batch folder, failed trials and gaps left out."""
    return np.array(list(trial_metric(folder, metric).values()), dtype=np.float64)


def trial_metric(folder: Path, metric: str) -> dict[int, float]:
    """:func:`metric_values` by trial number."""
    from coopnav.montecarlo import metric_by_trial

    return metric_by_trial(pq.read_table(folder / "trials.parquet"), metric)


def paired_ratio(errors: dict[int, float], base: dict[int, float]) -> float | None:
    """Mean of ``errors`` over the mean of ``base``, both over the trials both hold; None
    where they hold none or the base's mean is 0."""
    common = sorted(set(errors) & set(base))
    base_mean = sum(base[t] for t in common) / len(common) if common else 0.0
    return sum(errors[t] for t in common) / len(common) / base_mean if base_mean else None


def _case_progress(progress: Callable[[str, BatchProgress], None],
                   label: str) -> Callable[[BatchProgress], None]:
    return lambda state: progress(label, state)


def size_label(n: int) -> str:
    """Case label (and folder name) of group size ``n``."""
    return f"n{n}"


def group_size_cases(sizes: Sequence[int]) -> list[tuple[str, list[str]]]:
    """One cooperative case per group size, labelled by :func:`size_label`."""
    return [(size_label(n), [f"scenario.n_uavs={n}", "estimator=cooperative"]) for n in sizes]


def size_summaries(folders: dict[str, Path], sizes: Sequence[int]
                   ) -> list[tuple[int, dict[str, Any]]]:
    """``(n, summary)`` of the group sizes that have run, in order."""
    return [(n, read_summary(folders[size_label(n)])) for n in sizes
            if size_label(n) in folders]


def metric_stat(summary: dict[str, Any], metric: str, stat: str = "mean") -> float | None:
    """``summary["metrics"][metric][stat]``, or None where the metric is missing."""
    stats = summary.get("metrics", {}).get(metric)
    return None if stats is None else stats.get(stat)


def write_tables(rows: list[dict[str, Any]], out_dir: Path, title: str,
                 note: str) -> list[Path]:
    """Write ``rows`` (same keys each) as ``table.md`` (with ``title`` and ``note``) and
    ``table.csv`` into ``out_dir``; a missing value is ``n/a`` in Markdown, empty in CSV."""
    columns = list(rows[0]) if rows else []
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row[c] is None else _csv_value(row[c]) for c in columns])
    lines = [f"# {title}", "", note, "", "| " + " | ".join(columns) + " |",
             "| " + " | ".join("---" for _ in columns) + " |"]
    lines += ["| " + " | ".join(_md_value(row[c]) for c in columns) + " |" for row in rows]
    return [write_text(out_dir / "table.md", "\n".join(lines) + "\n"),
            write_text(out_dir / "table.csv", buffer.getvalue())]


def _csv_value(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def _md_value(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        # Three decimals, but small values (noise levels of a sweep) keep three digits.
        return f"{value:.3g}" if 0 < abs(value) < 0.01 else f"{value:.3f}"
    return str(value)
