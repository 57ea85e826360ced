"""The benchmark run: the chosen measurements in order, the machine, the targets, the table."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

from coopnav.bench import _breakdown, _cases, _flights, _loaded
from coopnav.bench._machine import describe_machine
from coopnav.bench._settings import FULL, QUICK, BenchSettings, Log
from coopnav.bench._targets import judge_targets
from coopnav.errors import CoopnavError

Measurement = Callable[[BenchSettings, Log], dict[str, Any]]

#: The measurements by part name, in the order they run. The trials come before the Monte
#: Carlo batches (the peak RSS after the per-vehicle trial is this process's alone) and the
#: start-up launches last (the children's peak RSS is then the batches' workers').
MEASUREMENTS: dict[str, Measurement] = {
    "kernel": _cases.weight_kernel,
    "interp": _cases.map_interpolation,
    "filter": _cases.filter_step,
    "offsets": _cases.offsets_step,
    "ekf": _cases.ekf_step,
    "floor": _cases.kernel_floor,
    "trials": _flights.trials,
    "bound": _flights.bound,
    "loaded": _loaded.loaded_trials,
    "breakdown": _breakdown.trial_breakdown,
    "mc": _flights.monte_carlo,
    "startup": _flights.startup,
}
PARTS = tuple(MEASUREMENTS)
#: Each trial figure and its kernels' floor (:func:`coopnav.bench._cases.kernel_floor`).
FLOORS = {
    "trial_tracked_s": "floor_trial_tracked_s",
    "trial_per_vehicle_s": "floor_trial_per_vehicle_s",
    "trial_n64_tracked_s": "floor_trial_n64_tracked_s",
}


def floor_ratios(figures: dict[str, Any]) -> dict[str, float]:
    """Each trial's time over its kernels' floor measured in the same run,
    ``trial_*_floor_ratio``: what the rest of the loop adds to the kernels, a figure that a
    machine's faster or slower spell moves much less than the seconds (issue 7: these
    machines are noisy). Only the trials whose floor was measured too."""
    return {trial.removesuffix("_s") + "_floor_ratio": figures[trial] / figures[floor]
            for trial, floor in FLOORS.items() if trial in figures and floor in figures}


#: Each bound figure and the trial of the same group size and flight.
BOUND_TRIALS = {"bound_s": "trial_tracked_s", "bound_n64_s": "trial_n64_tracked_s"}


def bound_ratios(figures: dict[str, Any]) -> dict[str, float]:
    """Each bound's time over the tracked trial's of the same group size measured in the same
    run (``bound_trial_ratio``, ``bound_n64_trial_ratio``): what the bound adds to a trial."""
    return {bound.removesuffix("_s") + "_trial_ratio": figures[bound] / figures[trial]
            for bound, trial in BOUND_TRIALS.items() if bound in figures and trial in figures}


def parse_parts(text: str | None) -> tuple[str, ...]:
    """The parts named in ``"kernel,filter"`` (``None``: all), in :data:`PARTS` order.

    Raises
    ------
    CoopnavError
        An unknown or no part.
    """
    if text is None:
        return PARTS
    names = {name.strip() for name in text.split(",") if name.strip()}
    unknown = sorted(names - set(PARTS))
    if unknown or not names:
        raise CoopnavError(f"--only {text!r}: unknown part {', '.join(unknown) or '(none)'}; "
                           f"parts: {','.join(PARTS)}")
    return tuple(part for part in PARTS if part in names)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_bench(quick: bool = False, parts: Iterable[str] = PARTS,
              log: Log = _stderr) -> dict[str, Any]:
    """Run the measurements of ``parts`` in one process with fixed seeds.

    Parameters
    ----------
    quick
        The reduced CI set (:data:`coopnav.bench._settings.QUICK`): the same figures from
        smaller problems, not judged against the targets.
    parts
        Names from :data:`PARTS`; they run in that order whatever the order given.
    log
        Receives a progress line per measurement step (stderr by default).

    Returns
    -------
    dict
        JSON-ready: ``quick``, ``parts``, the figures (flat keys) with a ``*_settings`` entry
        per measurement, ``bench_wall_s``, ``machine`` and ``targets``.

    Raises
    ------
    ValueError
        A part not in :data:`PARTS`.
    """
    wanted = set(parts)
    if not wanted <= set(PARTS):
        raise ValueError(f"unknown parts {sorted(wanted - set(PARTS))}; parts: {PARTS}")
    settings = QUICK if quick else FULL
    chosen = [part for part in PARTS if part in wanted]
    result: dict[str, Any] = {"quick": quick, "parts": chosen}
    started = time.perf_counter()
    for part in chosen:
        log(f"bench: {part}{' (quick)' if quick else ''}")
        part_started = time.perf_counter()
        result.update(MEASUREMENTS[part](settings, log))
        log(f"bench: {part} done in {time.perf_counter() - part_started:.1f} s")
    result.update(floor_ratios(result))
    result.update(bound_ratios(result))
    result["bench_wall_s"] = time.perf_counter() - started
    result["machine"] = describe_machine()
    result["targets"] = judge_targets(result, quick)
    return result


def format_table(result: dict[str, Any]) -> str:
    """A readable table of a :func:`run_bench` result: figure, value, target, met; then the
    settings of each measurement and the machine."""
    judged = result["targets"]["figures"]
    rows = [("figure", "value", "target", "met")]
    for key, value in result.items():
        if key in ("quick", "parts", "machine", "targets") or isinstance(value, dict):
            continue
        entry = judged.get(key)
        rows.append((key, _shown(value), entry["target"] if entry else "",
                     ("yes" if entry["met"] else "NO") if entry else ""))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = [f"coopnav bench ({'quick' if result['quick'] else 'full'}): "
             f"{result['targets']['note']}"]
    lines += ["  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True))
              .rstrip() for row in rows]
    settings = {key: value for key, value in result.items() if key.endswith("_settings")}
    for title, block in (*settings.items(), ("machine", result["machine"])):
        lines.append(f"{title}: " + ", ".join(f"{k}={_shown(v)}" for k, v in block.items()))
    return "\n".join(lines)


def _shown(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
