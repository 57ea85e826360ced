"""``distance-error``: CRL inter-UAV distance errors, measured and unmeasured pairs."""

from __future__ import annotations

from pathlib import Path

from coopnav.experiments._spec import (
    Study,
    group_size_cases,
    metric_stat,
    register,
    size_summaries,
    write_tables,
)

#: Group sizes of the paper's distance-error table.
SIZES = (3, 4, 7, 8, 15, 16)
#: Mean over trials of the distance error of directly measured pairs, m
#: (Yang et al., 2020, Table 3; docs/method.md section 6).
PAPER_MEASURED_M = {3: 0.611, 4: 0.572, 7: 0.607, 8: 0.590, 15: 0.604, 16: 0.595}
#: The same for pairs never measured directly, m; None: every pair is measured
#: (Yang et al., 2020, Table 3).
PAPER_UNMEASURED_M: dict[int, float | None] = {3: None, 4: None, 7: 0.859, 8: 0.730,
                                               15: 1.083, 16: 0.890}


def report(folders: dict[str, Path], out_dir: Path) -> list[Path]:
    """``table.md`` and ``table.csv``: per N the mean distance errors next to the paper's."""
    rows = []
    for n, summary in size_summaries(folders, SIZES):
        rows.append({
            "n_uavs": n,
            "trials": summary["trials_done"],
            "measured_m": metric_stat(summary, "distance_error_measured_m"),
            "measured_std_m": metric_stat(summary, "distance_error_measured_m", "std"),
            "paper_measured_m": PAPER_MEASURED_M[n],
            "unmeasured_m": metric_stat(summary, "distance_error_unmeasured_m"),
            "unmeasured_std_m": metric_stat(summary, "distance_error_unmeasured_m", "std"),
            "paper_unmeasured_m": PAPER_UNMEASURED_M[n],
        })
    note = ("CRL inter-UAV distance error, per trial averaged over time and pairs, mean "
            "(measured_m, unmeasured_m) and std (*_std_m) over trials. paper_*: Yang et "
            "al., 2020, Table 3 (docs/method.md section 6).")
    return write_tables(rows, out_dir, "CRL distance error (m)", note)


STUDY = register(Study(
    name="distance-error",
    description="CRL distance error of measured and unmeasured pairs for N in "
    "{3, 4, 7, 8, 15, 16} against the paper's Table 3",
    cases=group_size_cases(SIZES),
    report=report,
))
