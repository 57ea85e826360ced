"""Statistics of every metric over the finished trials of a batch (``summary.json``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

#: Columns that identify a trial rather than measure it.
ID_COLUMNS = frozenset({"trial", "seed_entropy", "seed_spawn_key", "config_sha256", "error"})
#: Percentiles reported for every metric, %.
PERCENTILES = (5, 25, 75, 95)


def metric_columns(table: pa.Table) -> list[str]:
    """The numeric columns of ``table`` that are metrics, in table order (a metric that is
    ``None`` in every trial has Arrow's null type)."""
    return [field.name for field in table.schema if field.name not in ID_COLUMNS
            and (pa.types.is_integer(field.type) or pa.types.is_floating(field.type)
                 or pa.types.is_null(field.type))]


def summarize_table(table: pa.Table) -> dict[str, Any]:
    """Trials done and failed, and per metric: count, mean, std (ddof 1), median, p5, p25,
    p75, p95, min and max over the trials that did not fail, leaving out missing values."""
    ok = finished_mask(table)
    metrics = {}
    for name in metric_columns(table):
        column = table.column(name).to_numpy(zero_copy_only=False).astype(np.float64)
        values = column[ok & np.isfinite(column)]
        metrics[name] = _statistics(values)
    return {"trials_done": int(ok.sum()), "trials_failed": int((~ok).sum()),
            "metrics": metrics}


def metric_by_trial(table: pa.Table, metric: str) -> dict[int, float]:
    """``metric`` by trial number over the trials that did not fail, missing values left
    out, in table order; empty where the table has no such column."""
    if metric not in table.column_names:
        return {}
    trials = (table.column("trial").to_pylist() if "trial" in table.column_names
              else list(range(table.num_rows)))
    values = table.column(metric).to_numpy(zero_copy_only=False).astype(np.float64)
    return {int(trial): float(value) for trial, value, ok in zip(trials, values,
                                                                 finished_mask(table),
                                                                 strict=True)
            if ok and np.isfinite(value)}


def finished_mask(table: pa.Table) -> np.ndarray:
    """Which rows of ``table`` are trials that did not fail (no ``error``)."""
    errors = (table.column("error").to_pylist() if "error" in table.column_names
              else [None] * table.num_rows)
    return np.array([error is None for error in errors], dtype=bool)


def _statistics(values: np.ndarray) -> dict[str, float | int | None]:
    if values.size == 0:
        return {"count": 0, "mean": None, "std": None, "median": None,
                **{f"p{q}": None for q in PERCENTILES}, "min": None, "max": None}
    return {
        "count": int(values.size),
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if values.size > 1 else None,
        "median": float(np.median(values)),
        **{f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES},
        "min": float(values.min()),
        "max": float(values.max()),
    }
