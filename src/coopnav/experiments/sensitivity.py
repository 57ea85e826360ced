"""``sensitivity-velocity``, ``sensitivity-yaw-rate``, ``sensitivity-magnetic``: N = 8 with one
sensor noise swept over the values of the authors' code (docs/method.md section 6)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from coopnav.experiments._figures import write_error_cdfs
from coopnav.experiments._spec import (
    BOUND_METRIC,
    ERROR_METRIC,
    Report,
    Study,
    metric_stat,
    paired_ratio,
    read_summary,
    register,
    trial_metric,
    write_tables,
)

#: Group size of every sensitivity sweep (the paper's baseline).
N_UAVS = 8


@dataclass(frozen=True)
class Sweep:
    """One swept sensor noise: its config key, values, baseline and the paper's verdicts."""

    name: str
    key: str
    quantity: str
    unit: str
    values: Sequence[float]
    baseline: float
    #: Values at which the paper saw the method break down (Yang et al., 2020, sec. V;
    #: docs/method.md section 6); it tolerated the others.
    degraded: Sequence[float] = ()

    def label(self, value: float) -> str:
        """Case label (folder name) of one value, e.g. ``0.3mps``."""
        return f"{value:g}{self.unit}"

    def cases(self) -> list[tuple[str, list[str]]]:
        """One N = 8 cooperative case per value."""
        return [(self.label(v), [f"scenario.n_uavs={N_UAVS}", "estimator=cooperative",
                                 f"{self.key}={float(v)!r}"]) for v in self.values]


def sweep_report(sweep: Sweep) -> Report:
    """The report of ``sweep``: a table per value and the CDFs with the baseline marked."""

    def report(folders: dict[str, Path], out_dir: Path) -> list[Path]:
        rows = []
        base = sweep.label(sweep.baseline)
        base_errors = trial_metric(folders[base], ERROR_METRIC) if base in folders else {}
        for value in sweep.values:
            label = sweep.label(value)
            if label not in folders:
                continue
            summary = read_summary(folders[label])
            rows.append({
                sweep.quantity: value,
                "baseline": "yes" if value == sweep.baseline else "",
                "trials": summary["trials_done"],
                "mean_m": metric_stat(summary, ERROR_METRIC),
                "std_m": metric_stat(summary, ERROR_METRIC, "std"),
                "median_m": metric_stat(summary, ERROR_METRIC, "median"),
                "p95_m": metric_stat(summary, ERROR_METRIC, "p95"),
                "ratio_to_baseline": paired_ratio(trial_metric(folders[label], ERROR_METRIC),
                                                  base_errors),
                "bound_m": metric_stat(summary, BOUND_METRIC),
                "efficiency": metric_stat(summary, "efficiency"),
                "dr_mean_m": metric_stat(summary, "dr_mean_position_error_m"),
                "paper": "degraded" if value in sweep.degraded else "tolerated",
            })
        note = (f"N = {N_UAVS}; error of the tracked UAV averaged over the flight, over trials; "
                "ratio_to_baseline: mean over the baseline value's mean, both over the trials "
                "both hold (trial i of every value flies from the same seed). bound_m: the "
                "tracked UAV's accuracy bound (docs/method.md section 10), efficiency: error "
                "over bound (about 0.89 for an efficient filter), means over trials: a value "
                "that raises the bound and keeps the efficiency is the sensors' and the map's "
                "limit, not the filter's. paper: the paper's verdict (Yang et al., 2020, sec. "
                f"V; docs/method.md section 6): the method tolerated every value but "
                f"{_listed(sweep)}.")
        written = write_tables(rows, out_dir, f"Sensitivity to {sweep.quantity}", note)
        labels = {label: label for label in map(sweep.label, sweep.values)}
        return written + write_error_cdfs(folders, labels, out_dir, "cdf",
                                          f"Sensitivity to {sweep.quantity}, N = {N_UAVS}",
                                          baseline=sweep.label(sweep.baseline))

    return report


def _listed(sweep: Sweep) -> str:
    return ", ".join(sweep.label(v) for v in sweep.degraded) or "none"


#: The three sweeps of the authors' code (docs/method.md section 6).
SWEEPS = (
    Sweep("sensitivity-velocity", "sensors.sigma_v_mps", "sigma_v_mps", "mps",
          (0.003, 0.03, 0.3, 3.0), 0.3, degraded=(3.0,)),
    Sweep("sensitivity-yaw-rate", "sensors.sigma_yaw_rate_dps", "sigma_yaw_rate_dps", "dps",
          (0.0005, 0.005, 0.05, 0.5), 0.005, degraded=(0.5,)),
    Sweep("sensitivity-magnetic", "sensors.sigma_mag_nt", "sigma_mag_nt", "nT",
          (1.0, 10.0, 50.0, 100.0), 10.0),
)

STUDIES = [register(Study(
    name=sweep.name,
    description=f"N = {N_UAVS}, {sweep.quantity} in "
    f"{{{', '.join(f'{v:g}' for v in sweep.values)}}}: CDFs with the baseline "
    f"{sweep.baseline:g} marked",
    cases=sweep.cases(),
    report=sweep_report(sweep),
)) for sweep in SWEEPS]
