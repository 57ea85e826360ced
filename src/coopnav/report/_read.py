"""Reading a result folder: what kind it is and its files, each error one clear line."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coopnav.errors import CoopnavError
from coopnav.provenance import HISTORY_FILE, read_history

if TYPE_CHECKING:
    import pyarrow as pa

STUDY_FILE = "study.json"
BATCH_FILE = "batch.json"
SUMMARY_FILE = "summary.json"
TRIALS_FILE = "trials.parquet"
CONFIG_FILE = "config.toml"
#: What to do about a folder that is not a result folder.
WHICH_FOLDER = "pass a folder written by coopnav run, mc or reproduce"
#: What to do about a damaged file of a result folder.
REWRITE = "rerun the command that wrote the folder"


def folder_kind(folder: Path) -> str:
    """``"run"``, ``"mc"``, ``"study"`` or ``"all"`` (a folder of studies), by its files.

    Raises
    ------
    CoopnavError
        The folder is missing, is a file, or holds none of these.
    """
    if not folder.exists():
        raise CoopnavError(f"{folder}: no such folder; {WHICH_FOLDER}")
    if not folder.is_dir():
        raise CoopnavError(f"{folder}: not a folder; {WHICH_FOLDER}")
    if (folder / STUDY_FILE).is_file():
        return "study"
    if (folder / BATCH_FILE).is_file():
        return "mc"
    if (folder / SUMMARY_FILE).is_file():
        return "run"
    if study_folders(folder):
        return "all"
    raise CoopnavError(f"{folder}: not a coopnav result folder (no {SUMMARY_FILE}, "
                       f"{BATCH_FILE} or {STUDY_FILE}, no study subfolders); {WHICH_FOLDER}")


def study_folders(folder: Path) -> list[Path]:
    """The subfolders of ``folder`` that are study folders, by name."""
    return sorted(sub for sub in folder.iterdir() if (sub / STUDY_FILE).is_file())


def read_json(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise CoopnavError(f"{path}: cannot be read ({err.strerror}); {REWRITE}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CoopnavError(f"{path}: not valid JSON ({_reason(err)}); {REWRITE}") from None
    if not isinstance(data, dict):
        raise CoopnavError(f"{path}: holds a JSON {type(data).__name__}, not an object; "
                           f"{REWRITE}")
    return data


def read_entries(folder: Path) -> list[dict[str, Any]]:
    """The entries of ``folder/history.jsonl``, oldest first (none without the file)."""
    path = folder / HISTORY_FILE
    try:
        entries = read_history(folder)
    except OSError as err:
        raise CoopnavError(f"{path}: cannot be read ({err.strerror}); {REWRITE}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CoopnavError(f"{path}: a line is not valid JSON ({_reason(err)}); fix or "
                           "delete that line") from None
    if not all(isinstance(entry, dict) for entry in entries):
        raise CoopnavError(f"{path}: a line is not a JSON object; fix or delete that line")
    return entries


def _reason(err: UnicodeDecodeError | json.JSONDecodeError) -> str:
    if isinstance(err, json.JSONDecodeError):
        return f"{err.msg} at line {err.lineno} column {err.colno}"
    return "not UTF-8 text"


def read_csv(path: Path) -> list[list[str]]:
    """The rows of a CSV file, header first."""
    try:
        with path.open(newline="", encoding="utf-8") as file:
            return [row for row in csv.reader(file) if row]
    except OSError as err:
        raise CoopnavError(f"{path}: cannot be read ({err.strerror}); {REWRITE}") from None
    except (UnicodeDecodeError, csv.Error) as err:
        raise CoopnavError(f"{path}: not a readable CSV table ({err}); {REWRITE}") from None


@dataclass(frozen=True)
class Trials:
    """What ``trials.parquet`` says beyond ``summary.json``.

    ``count``: the table's rows, the trials the folder holds (failed ones too);
    ``wall_time_s``: per trial that reports it; ``failed``: ``(trial, error)`` of the failed
    trials; ``errors_m``: ``mean_position_error_m`` of the trials that did not fail, None
    when the table has no such column.
    """

    count: int
    wall_time_s: list[float]
    failed: list[tuple[int, str]]
    errors_m: list[float] | None


def read_table(folder: Path) -> pa.Table | None:
    """``folder/trials.parquet``; None where the file is missing.

    Raises
    ------
    CoopnavError
        A ``trials.parquet`` that cannot be read.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = folder / TRIALS_FILE
    if not path.is_file():
        return None
    try:
        return pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        raise CoopnavError(f"{path}: not a readable Parquet table ({err}); {REWRITE}") from None


def read_trials(folder: Path) -> Trials | None:
    """``folder/trials.parquet`` as :class:`Trials`; None where the file is missing."""
    table = read_table(folder)
    if table is None:
        return None
    columns = table.to_pydict()
    count = table.num_rows
    trial = columns.get("trial", list(range(count)))
    error = columns.get("error", [None] * count)
    failed = [(int(t), str(e)) for t, e in zip(trial, error, strict=True) if e is not None]
    ok = [e is None for e in error]
    errors_m = None
    if "mean_position_error_m" in columns:
        errors_m = [v for v, good in zip(columns["mean_position_error_m"], ok, strict=True)
                    if good and _finite(v)]
    wall = [float(v) for v in columns.get("wall_time_s", []) if _finite(v)]
    return Trials(count=count, wall_time_s=wall, failed=failed, errors_m=errors_m)


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def held_trials(folder: Path) -> int | None:
    """How many trials the batch ``folder`` holds: the rows of ``trials.parquet``, else the
    done and failed trials of ``summary.json``; None where neither file is there."""
    trials = read_trials(folder)
    if trials is not None:
        return trials.count
    if not (folder / SUMMARY_FILE).is_file():
        return None
    summary = read_json(folder / SUMMARY_FILE)
    counts = [summary.get(key) for key in ("trials_done", "trials_failed")]
    return sum(int(c) for c in counts if isinstance(c, int)) if any(
        isinstance(c, int) for c in counts) else None
