"""``map-resolution``: N in {1, 4, 8, 16} on the 305 m map and the same map continued upward
to 3050 m, a smoother map with less to match (docs/method.md section 6)."""

from __future__ import annotations

from pathlib import Path

from coopnav.experiments._figures import write_error_boxes
from coopnav.experiments._spec import (
    ERROR_METRIC,
    Study,
    metric_stat,
    paired_ratio,
    read_summary,
    register,
    trial_metric,
    write_tables,
)
from coopnav.experiments.group_size import PAPER_MEAN_M, PAPER_STD_M

SIZES = (1, 4, 8, 16)
#: Map altitudes, m: the paper's map and the map continued up tenfold. The authors' code
#: uses 3005 m; the paper says 3050 m (docs/method.md section 6).
ALTITUDES_M = (305.0, 3050.0)


def case_label(altitude_m: float, n: int) -> str:
    """Case label (folder name), e.g. ``3050m-n8``."""
    return f"{altitude_m:g}m-n{n}"


def report(folders: dict[str, Path], out_dir: Path) -> list[Path]:
    """``table.md``/``table.csv`` (mean and std per N on both maps, their ratio) and the box
    plots ``boxes`` (PNG, SVG) of the per-trial errors."""
    low, high = ALTITUDES_M
    rows = []
    for n in SIZES:
        summaries = {alt: read_summary(folders[case_label(alt, n)]) for alt in ALTITUDES_M
                     if case_label(alt, n) in folders}
        if not summaries:
            continue
        row: dict[str, object] = {"n_uavs": n}
        for alt in ALTITUDES_M:
            summary = summaries.get(alt, {})
            row[f"trials_{alt:g}m"] = summary.get("trials_done")
            row[f"mean_{alt:g}m_m"] = metric_stat(summary, ERROR_METRIC)
            row[f"std_{alt:g}m_m"] = metric_stat(summary, ERROR_METRIC, "std")
            row[f"bound_{alt:g}m_m"] = metric_stat(summary, "crlb_drms_m")
        pair = [case_label(alt, n) for alt in ALTITUDES_M]
        row["ratio"] = (paired_ratio(*(trial_metric(folders[label], ERROR_METRIC)
                                       for label in reversed(pair)))
                        if all(label in folders for label in pair) else None)
        row[f"paper_mean_{low:g}m_m"] = PAPER_MEAN_M[n]
        row[f"paper_std_{low:g}m_m"] = PAPER_STD_M[n]
        rows.append(row)
    note = ("Error of the tracked UAV averaged over the flight, over trials, with the map at "
            f"{low:g} m and continued up to {high:g} m (the UAVs fly at the map's altitude); "
            "ratio = the smoother map's mean over the rougher's, both over the trials both "
            "hold. bound_*: the tracked UAV's accuracy bound (docs/method.md section 10), "
            f"mean over trials. The paper gives figures only at {low:g} m (Yang et al., 2020, "
            f"Table 2); at {high:g} m it reports that the error grows and that the group "
            "suffers less than a lone UAV (docs/method.md section 6).")
    written = write_tables(rows, out_dir, "Map resolution: position error (m)", note)
    layout = {f"N = {n}": {f"{alt:g} m": case_label(alt, n) for alt in ALTITUDES_M}
              for n in SIZES}
    return written + write_error_boxes(folders, layout, out_dir,
                                       "Map resolution: min, quartiles, median, max")


STUDY = register(Study(
    name="map-resolution",
    description="N in {1, 4, 8, 16} on the 305 m map and on it continued to 3050 m: box plots",
    cases=[(case_label(alt, n), [f"scenario.n_uavs={n}", "estimator=cooperative",
                                 f"map.altitude_m={alt!r}"])
           for alt in ALTITUDES_M for n in SIZES],
    report=report,
))
