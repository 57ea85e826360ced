"""``faults``: N = 8 through one fault at a time (issue 8), against the fault-free baseline.

Each fault is one case with the paper's Gaussian magnetic likelihood; the faults the
heavy-tailed likelihood is meant for (magnetometer outliers, map error) have a second case
with ``filter.likelihood = student-t``, and range outliers one with the EKF's range gate. The
table gives the error per case, its ratio to the baseline's, and the ranges the tracked UAV's
EKF rejected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from coopnav.experiments._figures import write_error_cdfs
from coopnav.experiments._spec import (
    Case,
    Study,
    metric_stat,
    read_summary,
    register,
    write_tables,
)

#: Group size of the study (the paper's baseline).
N_UAVS = 8
#: The label of the fault-free case.
BASELINE = "baseline"
#: The robust variants: a case label suffix and its overrides.
STUDENT_T = ("student-t", ["filter.likelihood=student-t"])
GATED = ("gated", ["filter.range_gate_probability=0.999"])


@dataclass(frozen=True)
class Fault:
    """One fault of the study: label, what it is, its overrides, and its robust variants."""

    label: str
    description: str
    overrides: tuple[str, ...]
    robust: tuple[tuple[str, list[str]], ...] = ()


#: The faults, at sizes that matter over an hour yet leave the group flying.
FAULTS = (
    Fault("link-loss", "every link fails 10 % of the steps", ("comms.loss_probability=0.1",)),
    Fault("link-outage", "UAVs 0-3 cut from each other from 300 s to 900 s",
          ("faults.link_outages=[{uavs=[0, 1, 2, 3], start_s=300, end_s=900}]",)),
    Fault("uav-loss", "UAV 3 lost at 300 s and UAV 6 at 600 s (found by their silence)",
          ("faults.uav_loss=[{uav=3, time_s=300}, {uav=6, time_s=600}]",)),
    Fault("range-outliers", "5 % of ranges off by 50 m x t(3)",
          ("faults.range_outliers={rate=0.05, sigma_m=50}",), (GATED,)),
    Fault("range-bias", "UAV 1's radio reads 5 m long",
          ("faults.range_bias={bias_m=5, uavs=[1]}",)),
    Fault("mag-outliers", "5 % of magnetometer readings off by 500 nT x t(3)",
          ("faults.mag_outliers={rate=0.05, sigma_nt=500}",), (STUDENT_T,)),
    Fault("mag-dropouts", "20 % of magnetometer readings missing",
          ("faults.mag_dropouts={rate=0.2}",)),
    Fault("mag-bias", "UAV 0's magnetometer reads 30 nT high",
          ("faults.mag_bias={bias_nt=30, uavs=[0]}",)),
    Fault("mag-drift", "every magnetometer drifts 0.01 nT/s (36 nT an hour)",
          ("faults.mag_bias={drift_ntps=0.01}",)),
    Fault("map-error", "truth = map + 20 nT error field, 2 km correlation",
          ("map.truth.kind=error-field", "map.truth.error_std_nt=20.0"), (STUDENT_T,)),
    Fault("map-altitude", "truth flown 50 m above the map",
          ("faults.truth_altitude_offset_m=50",), (STUDENT_T,)),
    Fault("initial-error", "group 50 m off in x and y, 1 deg heading error at GNSS loss",
          ("faults.initial_error={offset_m=[50, 50], heading_deg=1}",)),
)

_COMMON = [f"scenario.n_uavs={N_UAVS}", "estimator=cooperative"]


def fault_cases() -> list[Case]:
    """The baseline, then every fault, each followed by its robust variants."""
    cases: list[Case] = [(BASELINE, list(_COMMON))]
    for fault in FAULTS:
        cases.append((fault.label, [*_COMMON, *fault.overrides]))
        cases += [(f"{fault.label}-{suffix}", [*_COMMON, *fault.overrides, *extra])
                  for suffix, extra in fault.robust]
    return cases


def _describe(label: str) -> tuple[str, str]:
    """What case ``label`` is: (fault description, estimator variant)."""
    for fault in FAULTS:
        if label == fault.label:
            return fault.description, "paper"
        for suffix, extra in fault.robust:
            if label == f"{fault.label}-{suffix}":
                return fault.description, ", ".join(extra)
    return "none", "paper"


def report(folders: dict[str, Path], out_dir: Path) -> list[Path]:
    """``table.md``/``table.csv`` of the error per case against the baseline, and the CDFs."""
    base = read_summary(folders[BASELINE]) if BASELINE in folders else None
    base_mean = metric_stat(base, "mean_position_error_m") if base else None
    rows = []
    for label, folder in folders.items():
        summary = read_summary(folder)
        mean = metric_stat(summary, "mean_position_error_m")
        fault, variant = _describe(label)
        rows.append({
            "case": label,
            "fault": fault,
            "estimator": variant,
            "trials": summary["trials_done"],
            "mean_m": mean,
            "std_m": metric_stat(summary, "mean_position_error_m", "std"),
            "ratio_to_baseline": mean / base_mean if mean is not None and base_mean else None,
            "dr_mean_m": metric_stat(summary, "dr_mean_position_error_m"),
            "rejected_ranges": metric_stat(summary, "rejected_ranges"),
        })
    note = (f"N = {N_UAVS}; error of the tracked UAV averaged over the flight, mean and std "
            "over trials; ratio: mean over the baseline's mean. estimator: paper (Gaussian "
            "likelihood, no range gate) or the robust setting named. rejected_ranges: ranges "
            "the tracked UAV's EKF gate rejected, mean per trial.")
    written = write_tables(rows, out_dir, "Faults: error with and without each fault", note)
    return written + write_error_cdfs(folders, {label: label for label in folders}, out_dir,
                                      "cdf", f"Faults, N = {N_UAVS}", baseline=BASELINE)


STUDY = register(Study(
    name="faults",
    description=f"N = {N_UAVS} through one fault at a time (link loss and outage, UAV loss, range "
    "outliers and bias, magnetometer outliers, dropouts, bias and drift, map error, initial "
    "error), Gaussian against Student-t likelihood: error per case vs the baseline",
    cases=fault_cases(),
    report=report,
))
