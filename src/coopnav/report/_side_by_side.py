"""Folders that fly one study in different ways (another filter, another mode), side by side.

Trial ``i`` of a case flies from child ``i`` of the root seed in every folder of the same
study and seed: the same lanes, sensor noise and biases (the flights differ only as far as
the UAVs steer on their own estimates, docs/method.md section 5). So the folders are compared
trial by trial: per case, each folder's mean error and its difference from a reference
folder over the trials both hold, whose Monte Carlo error is that of the mean of the
per-trial differences. The flights' own spread cancels out of it, so it is much smaller than
that of two independent means.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from coopnav.report._blocks import Block, Bullets, Heading, Paragraph, Table, format_value
from coopnav.report._paper import CONFIDENCE, ERROR_COLUMN, margin
from coopnav.report._read import STUDY_FILE, read_json, read_table

#: The per-trial metric compared.
METRIC = "mean_position_error_m"

EXPLANATION = (
    "Each case of the folders below flies the same flights (trial i from child i of the same "
    "root seed: the same lanes, noise and biases; the paths differ only as far as the UAVs "
    "steer on their own estimates). mean_m: the folder's mean over its trials of the "
    "tracked UAV's flight-averaged position error, as in its table. paired: the trials both "
    "it and the reference hold; minus_reference_m: the mean over them of its error minus "
    f"the reference's, trial by trial; {ERROR_COLUMN}: the half-width of that mean's "
    f"{CONFIDENCE * 100:.0f} % interval, Student's t quantile times the per-trial "
    "differences' std over the square root of their count; beyond: whether the difference "
    "is larger, so that the trials alone do not explain it. The reference is the folder "
    "with the fewest overrides of the study's preset, then the most trials.")


def side_by_side_blocks(folders: list[Path], level: int) -> list[Block]:
    """A section per study flown in two or more of ``folders`` (study folders) with the same
    seed; nothing where every study is flown once."""
    groups: dict[tuple[str, str], list[Path]] = {}
    for folder in folders:
        study = read_json(folder / STUDY_FILE)
        key = (str(study.get("study")), str(study.get("seed")))
        groups.setdefault(key, []).append(folder)
    blocks: list[Block] = []
    for (name, seed), group in groups.items():
        if len(group) > 1:
            blocks += _group_blocks(name, seed, group, level + 1)
    return [Heading("Side by side", level), Paragraph(EXPLANATION), *blocks] if blocks else []


def _group_blocks(name: str, seed: str, group: list[Path], level: int) -> list[Block]:
    studies = {folder: read_json(folder / STUDY_FILE) for folder in group}
    values = {folder: {label: trial_values(folder / label)
                       for label in map(str, studies[folder].get("cases", []))}
              for folder in group}
    reference = min(group, key=lambda folder: (
        len(studies[folder].get("overrides") or []),
        -sum(len(trials) for trials in values[folder].values()), folder.name))
    ordered = [reference, *(folder for folder in group if folder != reference)]
    labels = list(dict.fromkeys(label for folder in ordered for label in values[folder]))
    rows = []
    for label in labels:
        base = values[reference].get(label, {})
        for folder in ordered:
            own = values[folder].get(label, {})
            if not own:
                continue
            mean = format_value(statistics.fmean(own.values()))
            cells = ["reference", "", "", ""] if folder == reference else _paired(base, own)
            rows.append([label, folder.name, str(len(own)), mean, *cells])
    overrides = [f"{folder.name}/: {', '.join(map(str, studies[folder].get('overrides') or []))}"
                 f"{' (reference)' if folder == reference else ''}" for folder in ordered]
    return [Heading(f"Study {name}, seed {seed}: {len(group)} folders", level),
            Paragraph("Their overrides of every case:"), Bullets(overrides),
            Table(["case", "folder", "trials", "mean_m", "paired", "minus_reference_m",
                   ERROR_COLUMN, "beyond"], rows)]


def _paired(base: dict[int, float], own: dict[int, float]) -> list[str]:
    """Cells paired count, mean difference, its MC error and beyond, over the common trials."""
    common = sorted(set(base) & set(own))
    if not common:
        return ["0", "n/a", "n/a", "n/a"]
    differences = [own[trial] - base[trial] for trial in common]
    mean = statistics.fmean(differences)
    if len(common) < 2:
        return [str(len(common)), format_value(mean), "n/a", "n/a"]
    error = margin([(statistics.variance(differences) / len(common), len(common) - 1.0)])
    if error is None:
        return [str(len(common)), format_value(mean), "n/a", "n/a"]
    beyond = "yes" if abs(mean) > error else "no"
    return [str(len(common)), format_value(mean), format_value(error), beyond]


def trial_values(case: Path) -> dict[int, float]:
    """The case folder's :data:`METRIC` by trial, finished trials with a finite value only;
    empty without a ``trials.parquet`` or without the metric in it.

    Raises
    ------
    CoopnavError
        A ``trials.parquet`` that cannot be read.
    """
    from coopnav.montecarlo import metric_by_trial

    table = read_table(case)
    return {} if table is None else metric_by_trial(table, METRIC)
