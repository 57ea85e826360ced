"""``schedule``: the paper's matchings against Knodel's and the full cycle for N in
{4, 8, 16}: what the faster gossip buys."""

from __future__ import annotations

from pathlib import Path

from coopnav.comms import make_schedule, rounds_by_phase
from coopnav.experiments._figures import write_error_boxes
from coopnav.experiments._spec import (
    Study,
    metric_stat,
    read_summary,
    register,
    write_tables,
)
from coopnav.experiments.group_size import PAPER_MEAN_M, PAPER_STD_M

SIZES = (4, 8, 16)
SCHEDULES = ("paper", "knodel", "full")


def case_label(schedule: str, n: int) -> str:
    """Case label (folder name), e.g. ``knodel-n8``."""
    return f"{schedule}-n{n}"


def report(folders: dict[str, Path], out_dir: Path) -> list[Path]:
    """``table.md``/``table.csv`` (per N and schedule: gossip rounds, measured pairs, position
    and distance errors) and the box plots ``boxes`` (PNG, SVG)."""
    rows = []
    for n in SIZES:
        for name in SCHEDULES:
            label = case_label(name, n)
            if label not in folders:
                continue
            summary = read_summary(folders[label])
            schedule = make_schedule(name, n)
            rows.append({
                "n_uavs": n,
                "schedule": name,
                "rounds": max(rounds_by_phase(schedule)),
                "measured_pairs": len(schedule.measured_pairs),
                "trials": summary["trials_done"],
                "mean_m": metric_stat(summary, "mean_position_error_m"),
                "std_m": metric_stat(summary, "mean_position_error_m", "std"),
                "bound_m": metric_stat(summary, "crlb_drms_m"),
                "efficiency": metric_stat(summary, "efficiency"),
                "measured_m": metric_stat(summary, "distance_error_measured_m"),
                "unmeasured_m": metric_stat(summary, "distance_error_unmeasured_m"),
                "paper_mean_m": PAPER_MEAN_M[n] if name == "paper" else None,
                "paper_std_m": PAPER_STD_M[n] if name == "paper" else None,
            })
    note = ("rounds: radio steps until every UAV holds every other's reading, worst start; "
            "measured_pairs: pairs that range directly. mean_m, std_m: error of the tracked UAV "
            "averaged over the flight, over trials; bound_m: the tracked UAV's accuracy bound "
            "(docs/method.md section 10), efficiency: error over bound, means over trials; "
            "measured_m, unmeasured_m: CRL distance errors. paper_mean_m, paper_std_m: Yang et "
            "al., 2020, Table 2 (paper schedule only).")
    written = write_tables(rows, out_dir, "Schedule: gossip speed against error", note)
    layout = {f"N = {n}": {name: case_label(name, n) for name in SCHEDULES} for n in SIZES}
    return written + write_error_boxes(folders, layout, out_dir,
                                       "Schedules: min, quartiles, median, max")


STUDY = register(Study(
    name="schedule",
    description="paper vs knodel vs full matchings for N in {4, 8, 16}: rounds, errors, box plots",
    cases=[(case_label(name, n), [f"scenario.n_uavs={n}", "estimator=cooperative",
                                  f'comms.schedule="{name}"'])
           for n in SIZES for name in SCHEDULES],
    report=report,
))
