"""The commands that repeat a result folder as it is on disk.

The last command in ``history.jsonl`` holds the options a user typed (``--set``, ``--config``,
``--preset``, the backend), but its ``--trials`` may be fewer than the folder holds (a batch
rerun with ``--trials 4`` keeps the 40 trials on disk) and its ``--case`` may name only part of
the cases on disk. So the count of trials comes from the folder (``trials.parquet`` rows), the
cases from the case folders, and without a history a study's command comes from its
``study.json``, a batch's from its ``config.toml`` and ``batch.json``, a run's from its
``config.toml`` and the seed in ``summary.json``.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

from coopnav.report._read import (
    BATCH_FILE,
    CONFIG_FILE,
    STUDY_FILE,
    SUMMARY_FILE,
    held_trials,
    read_entries,
    read_json,
    study_folders,
)

TRIALS = "--trials"
CASE = "--case"
#: The name ``coopnav reproduce`` takes for every study.
ALL = "all"


def repeat_commands(folder: Path, kind: str) -> list[str]:
    """Shell lines that, run again, give ``folder`` as it is (a rerun resumes what is on disk,
    so finished trials are not flown again); none where the folder does not tell.

    ``kind`` is the folder's kind (``run``, ``mc``, ``study`` or ``all``).
    """
    last = _last_command(folder)
    if kind == "run":
        command = last if last is not None else run_command(folder)
        return [] if command is None else [shlex.join(command)]
    if kind == "mc":
        command = batch_command(folder, last)
        return [] if command is None else [shlex.join(command)]
    if kind == "study":
        return [shlex.join(c) for c in study_commands(folder, last)]
    return [shlex.join(c) for c in _all_commands(folder, last)]


def _last_command(folder: Path) -> list[str] | None:
    """The tokens of the last command in ``folder/history.jsonl``, None without one."""
    entries = read_entries(folder)
    command = entries[-1].get("command") if entries else None
    if not isinstance(command, str):
        return None
    try:
        tokens = shlex.split(command)
    except ValueError:
        return None
    return tokens if tokens[:1] == ["coopnav"] and len(tokens) > 1 else None


def run_command(folder: Path) -> list[str] | None:
    """``coopnav run`` of the folder's ``config.toml`` and seed (its ``summary.json``)."""
    if not (folder / CONFIG_FILE).is_file():
        return None
    seed = read_json(folder / SUMMARY_FILE).get("seed")
    if not isinstance(seed, int):
        return None
    return ["coopnav", "run", "--config", str(folder / CONFIG_FILE), "--seed", str(seed),
            "--out", str(folder)]


def batch_command(folder: Path, last: list[str] | None) -> list[str] | None:
    """``coopnav mc`` with the trial count ``folder`` holds: the last command's other options,
    or without one the folder's ``config.toml`` and root seed."""
    count = held_trials(folder)
    if last is not None and last[1] == "mc":
        return last if count is None else with_options(last, 2, {TRIALS: [str(count)]})
    if count is None or not (folder / CONFIG_FILE).is_file() or not (
            folder / BATCH_FILE).is_file():
        return None
    seed = read_json(folder / BATCH_FILE).get("seed", 0)
    return ["coopnav", "mc", TRIALS, str(count), "--config", str(folder / CONFIG_FILE),
            "--seed", str(seed), "--out", str(folder)]


def study_commands(folder: Path, last: list[str] | None) -> list[list[str]]:
    """``coopnav reproduce NAME``, one command per trial count the cases hold (the cases named
    with ``--case`` where they are not all of them)."""
    study = read_json(folder / STUDY_FILE)
    name = str(study.get("study", folder.name))
    base = last if last is not None and last[1:3] == ["reproduce", name] else _from_study(
        folder, study)
    labels = [str(label) for label in study.get("cases", [])]
    held = {label: held_trials(folder / label) for label in labels}
    by_count: dict[int, list[str]] = {}
    for label, count in held.items():
        if count is not None:
            by_count.setdefault(count, []).append(label)
    if not by_count:
        return [base]
    return [with_options(base, 3, {
        TRIALS: [str(count)],
        CASE: [] if len(by_count) == 1 and len(cases) == len(labels) else cases})
        for count, cases in sorted(by_count.items(), reverse=True)]


def _from_study(folder: Path, study: dict[str, Any]) -> list[str]:
    """The ``coopnav reproduce`` command ``study.json`` records the options of."""
    command = ["coopnav", "reproduce", str(study.get("study", folder.name)),
               TRIALS, str(study.get("trials", 200))]
    if study.get("duration_s") is not None:
        command += ["--duration", f"{float(study['duration_s']):g}"]
    if study.get("particles") is not None:
        command += ["--particles", str(study["particles"])]
    for override in study.get("overrides", []) or []:
        command += ["--set", str(override)]
    return [*command, "--seed", str(study.get("seed", 0)), "--out", str(folder)]


def _all_commands(folder: Path, last: list[str] | None) -> list[list[str]]:
    """``coopnav reproduce all`` where every case of every study holds the same trials, else
    one command per study."""
    studies = study_folders(folder)
    per_study = [study_commands(sub, _last_command(sub)) for sub in studies]
    counts = {_option(c, TRIALS) for commands in per_study for c in commands}
    whole = all(_option(c, CASE) is None for commands in per_study for c in commands)
    if last is not None and last[1:3] == ["reproduce", ALL] and whole and len(counts) == 1:
        count = counts.pop()
        return [last if count is None else with_options(last, 3, {TRIALS: [count]})]
    return [c for commands in per_study for c in commands]


def with_options(command: list[str], at: int, options: dict[str, list[str]]) -> list[str]:
    """``command`` without the value options named in ``options`` (``--x V`` or ``--x=V``),
    then each of them once per value, inserted after the first ``at`` tokens."""
    kept: list[str] = []
    skip = False
    for token in command:
        if skip:
            skip = False
        elif token in options:
            skip = True
        elif token.split("=", 1)[0] not in options:
            kept.append(token)
    added = [token for option, values in options.items() for value in values
             for token in (option, value)]
    return [*kept[:at], *added, *kept[at:]]


def _option(command: list[str], option: str) -> str | None:
    """The first value of ``option`` in ``command``; None where it is not given."""
    for i, token in enumerate(command):
        if token == option and i + 1 < len(command):
            return command[i + 1]
        if token.startswith(option + "="):
            return token.split("=", 1)[1]
    return None
