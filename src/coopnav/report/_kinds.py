"""The body of a report for each kind of folder: run, Monte Carlo batch, study, all studies."""

from __future__ import annotations

import io
import statistics
import tomllib
from pathlib import Path
from typing import Any

from coopnav.config._section import leaves
from coopnav.provenance import HISTORY_FILE
from coopnav.report._blocks import (
    Block,
    Bullets,
    Caveat,
    Code,
    Figure,
    Heading,
    Paragraph,
    Table,
    format_cell,
    format_seconds,
    format_value,
)
from coopnav.report._captions import histogram_caption
from coopnav.report._paper import comparison_blocks
from coopnav.report._read import (
    BATCH_FILE,
    STUDY_FILE,
    SUMMARY_FILE,
    read_csv,
    read_json,
    read_trials,
    study_folders,
)
from coopnav.report._repeat import repeat_commands
from coopnav.report._scale import scale_caveat, study_scale
from coopnav.report._sections import config_blocks, figure_blocks, history_blocks, read_text
from coopnav.report._side_by_side import side_by_side_blocks

#: Statistics of a metric in a batch's ``summary.json``, in table order.
STATISTICS = ("count", "mean", "std", "median", "p5", "p25", "p75", "p95")
#: Statistics of the key results table of a batch.
KEY_STATISTICS = ("mean", "median", "p95")
#: The key results, first in every run and batch report, and what each is.
KEY_METRICS = {
    "mean_position_error_m": "the tracked UAV's position error, averaged over the flight (m)",
    "mean_position_error_all_m": "every UAV's position error, averaged over the flight (m)",
    "final_position_error_m": "the tracked UAV's position error at the end of the flight (m)",
    "dr_mean_position_error_m": "dead reckoning's error of the tracked UAV in the same "
                                "flight, averaged over it (m)",
    "crlb_drms_m": "the tracked UAV's accuracy bound (posterior Cramer-Rao bound, DRMS), "
                   "averaged over the flight (m)",
    "efficiency": "error over bound: about 0.89 for an efficient filter",
    "distance_error_measured_m": "error of the inter-UAV distances the EKF measured (m)",
    "distance_error_unmeasured_m": "error of the inter-UAV distances it did not measure (m)",
}
#: The histogram of a batch's position error, written beside the report for report.md.
HISTOGRAM_FILE = "report-histogram.png"


def run_blocks(folder: Path, root: Path, level: int) -> tuple[list[Block], list[Block]]:
    """One trial: its key results, every scalar metric and its plots; and its config, for
    the end of the report."""
    summary = read_json(folder / SUMMARY_FILE)
    key = [[name, format_value(summary[name]), meaning] for name, meaning in KEY_METRICS.items()
           if name in summary]
    rows = [[name, format_value(value)] for name, value in summary.items()
            if value is None or isinstance(value, str | int | float)]
    blocks: list[Block] = [Heading("Key results", level),
                           Table(["metric", "value", "what it is"], key),
                           Heading("Every metric", level), Table(["metric", "value"], rows)]
    blocks += figure_blocks(folder, root, level)
    if (folder / "timeseries.nc").is_file():
        blocks.append(Paragraph("The time series per UAV and step (truth, odometry, sensor "
                                "readings, estimates, errors) are in timeseries.nc (netCDF)."))
    return blocks, config_blocks(folder, level)


def batch_blocks(folder: Path, level: int) -> tuple[list[Block], list[Block]]:
    """A Monte Carlo batch: its key results, statistics of every metric, failed trials, trial
    times and the histogram of the position error; and its config, for the end."""
    summary = read_json(folder / SUMMARY_FILE)
    batch = read_json(folder / BATCH_FILE)
    metrics = summary.get("metrics", {})
    blocks: list[Block] = [
        Heading("Key results", level),
        Paragraph(f"{summary.get('trials_done', 0)} trials done, "
                  f"{summary.get('trials_failed', 0)} failed; statistics over the trials "
                  "that did not fail."),
        Table(["metric", *KEY_STATISTICS, "what it is"],
              [[name, *(format_value(metrics[name].get(s)) for s in KEY_STATISTICS), meaning]
               for name, meaning in KEY_METRICS.items() if isinstance(metrics.get(name), dict)]),
        Heading("Metric statistics over the trials that did not fail", level),
        Paragraph(f"Root seed {format_value(batch.get('seed'))}, config sha256 "
                  f"{format_value(batch.get('config_sha256'))}."),
        Table(["metric", *STATISTICS],
              [[name, *(format_value(stats.get(s)) for s in STATISTICS)]
               for name, stats in metrics.items()]),
    ]
    tail = config_blocks(folder, level)
    trials = read_trials(folder)
    if trials is None:
        return [*blocks, Paragraph(f"No trials.parquet in {folder}.")], tail
    if trials.failed:
        blocks += [Heading("Failed trials", level),
                   Table(["trial", "error"], [[str(t), e] for t, e in trials.failed])]
    if trials.wall_time_s:
        blocks.append(Paragraph(
            f"Trial wall time: {format_seconds(sum(trials.wall_time_s))} in all, "
            f"{format_seconds(statistics.fmean(trials.wall_time_s))} per trial on average "
            f"over {len(trials.wall_time_s)} trials."))
    if trials.errors_m:
        blocks += [Heading("Figures", level),
                   Figure(path=HISTOGRAM_FILE, data=_histogram_png(trials.errors_m),
                          mime="image/png", generated=True,
                          caption=histogram_caption(len(trials.errors_m)))]
    return blocks, tail


def _histogram_png(errors_m: list[float]) -> bytes:
    from matplotlib.figure import Figure as PlotFigure

    figure = PlotFigure(figsize=(6.0, 3.5), layout="constrained")
    ax = figure.add_subplot()
    ax.hist(errors_m, bins="auto", color="tab:blue", edgecolor="white")
    ax.set_xlabel("mean position error of the tracked UAV (m)")
    ax.set_ylabel("trials")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    return buffer.getvalue()


def study_description(folder: Path) -> str:
    """The study's name and description, from its ``study.json``."""
    study = read_json(folder / STUDY_FILE)
    return f"Study {format_value(study.get('study'))}: {format_value(study.get('description'))}."


def study_blocks(folder: Path, root: Path, level: int) -> tuple[list[Block], list[Block]]:
    """One of the paper's studies: its table (behind the caveat where it ran at another
    scale than the paper), the comparison with the paper, figures, settings and cases; and
    the cases' configs, for the end."""
    study = read_json(folder / STUDY_FILE)
    settings = [
        ["study", format_value(study.get("study"))],
        ["seed", format_value(study.get("seed"))],
        ["trials per case", format_value(study.get("trials"))],
        ["flight time (s)", _or_paper(study.get("duration_s"))],
        ["particles per filter", _or_paper(study.get("particles"))],
        ["overrides of every case", format_value(study.get("overrides")) or "none"],
        ["cases", format_value(study.get("cases"))],
    ]
    caveat = scale_caveat(study_scale(folder))
    blocks = _table_blocks(folder, level, caveat)
    blocks += figure_blocks(folder, root, level)
    blocks += [Heading("Settings", level),
               Paragraph("The options study.json records of the study's last run:"),
               Table(["setting", "value"], settings)]
    cases, configs = _case_blocks(folder, [str(label) for label in study.get("cases", [])],
                                  level)
    return [*blocks, *cases], configs


def _or_paper(value: Any) -> str:
    return "the paper's" if value is None else format_value(value)


def _table_blocks(folder: Path, level: int, caveat: str | None) -> list[Block]:
    warning: list[Block] = [] if caveat is None else [Caveat(caveat)]
    blocks: list[Block] = [Heading("Key results: the study's table", level), *warning]
    title, note = _table_title(folder / "table.md")
    blocks += [Paragraph(text) for text in (title, note) if text]
    path = folder / "table.csv"
    if not path.is_file():
        return [*blocks, Paragraph(f"No table.csv in {folder}: the study has written no "
                                   "table yet.")]
    header, *rows = read_csv(path) or [[]]
    blocks.append(Table(header, [[format_cell(cell) for cell in row] for row in rows]))
    return [*blocks, Heading("Comparison with the paper", level), *warning,
            *comparison_blocks(header, rows)]


def _table_title(path: Path) -> tuple[str, str]:
    """The title and note above the pipe table of ``table.md`` (empty without the file)."""
    if not path.is_file():
        return "", ""
    head = read_text(path).split("\n|", 1)[0].strip().splitlines()
    title = " ".join(line.lstrip("#").strip() for line in head if line.startswith("#"))
    note = " ".join(line.strip() for line in head if line.strip() and not line.startswith("#"))
    return title, note


def _case_blocks(folder: Path, labels: list[str], level: int
                 ) -> tuple[list[Block], list[Block]]:
    """The cases' trials and wall times; and their configs (folded in HTML): the first
    case's whole, every other's as the keys in which it differs from the first."""
    lines: list[str] = []
    configs: list[Block] = []
    first: tuple[str, dict[str, Any]] | None = None
    for label in labels:
        case = folder / label
        if not (case / SUMMARY_FILE).is_file():
            lines.append(f"{label}: not run yet (no {label}/{SUMMARY_FILE})")
            continue
        summary = read_json(case / SUMMARY_FILE)
        trials = read_trials(case)
        wall = "" if trials is None or not trials.wall_time_s else (
            f"; mean trial wall time {format_seconds(statistics.fmean(trials.wall_time_s))}")
        lines.append(f"{label}: {summary.get('trials_done', 0)} trials done, "
                     f"{summary.get('trials_failed', 0)} failed{wall}")
        if not (case / "config.toml").is_file():
            continue
        text = read_text(case / "config.toml")
        leaves = _toml_leaves(text)
        if first is None or leaves is None:
            first = first or (None if leaves is None else (label, leaves))
            configs.append(Code(text, summary=f"{label}/config.toml"))
            continue
        differ = [f"{key} = {value!r}" for key, value in leaves.items()
                  if first[1].get(key, object()) != value]
        configs.append(Code("\n".join(differ) or "(the same)",
                            summary=f"{label}/config.toml: the keys that differ from "
                            f"{first[0]}/config.toml"))
    blocks: list[Block] = [Heading("Cases", level), Bullets(lines)]
    return blocks, [Heading("Case configs", level), *configs] if configs else []


def _toml_leaves(text: str) -> dict[str, Any] | None:
    """The dotted keys of a TOML text and their values; None for a text that is not TOML
    (shown whole)."""
    try:
        return leaves(tomllib.loads(text))
    except tomllib.TOMLDecodeError:
        return None


def all_blocks(folder: Path, root: Path, level: int) -> tuple[list[Block], list[Block]]:
    """The studies flown in several folders side by side, then every study folder in
    ``folder``, one section each, its table first; and the case configs of every study, for
    the end."""
    blocks: list[Block] = side_by_side_blocks(study_folders(folder), level)
    tail: list[Block] = []
    for sub in study_folders(folder):
        name = str(read_json(sub / STUDY_FILE).get("study", sub.name))
        body, configs = study_blocks(sub, root, level + 1)
        blocks += [Heading(f"Study {name} ({sub.name}/)", level),
                   Paragraph(study_description(sub)), *body]
        if (sub / HISTORY_FILE).is_file():
            blocks += history_blocks(sub, level + 1, repeat_commands(sub, "study"))
        if configs:
            tail += [Heading(f"Configs of study {name} ({sub.name}/)", level), *configs[1:]]
    return blocks, tail
