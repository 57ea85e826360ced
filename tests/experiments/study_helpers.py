"""Study case folders built by hand, for the tests of the studies' tables."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from coopnav.montecarlo import summarize_table


def trials_case(folder: Path, columns: Mapping[str, Sequence[float | None]]) -> None:
    """A case folder of a trials table with ``columns`` (one entry a trial, none failed) and
    its summary, as ``coopnav mc`` writes it."""
    folder.mkdir(parents=True)
    trials = len(next(iter(columns.values())))
    table = pa.table({"trial": list(range(trials)), "error": pa.nulls(trials, pa.string()),
                      **columns})
    pq.write_table(table, folder / "trials.parquet")
    (folder / "summary.json").write_text(json.dumps(summarize_table(table)))
