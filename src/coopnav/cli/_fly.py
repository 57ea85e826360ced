"""``coopnav run`` (one trial) and ``coopnav bound`` (the accuracy bound of a scenario)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Annotated, Any

import typer

from coopnav.cli._app import (
    Command,
    ConfigFileOpt,
    OverridesOpt,
    PresetOpt,
    app,
    flag,
    print_json,
    print_table,
    user_errors,
)
from coopnav.cli._progress import interruptible, progress_display
from coopnav.errors import CoopnavError

#: Frames of ``coopnav run --animate``.
ANIMATION_FRAMES = 60


@app.command("run", cls=Command)
@user_errors
def run(
    out: Annotated[Path, typer.Option("--out", help="Folder for the run's files.")] = Path(
        "coopnav-run"),
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    seed: Annotated[int, typer.Option(help="Trial seed.")] = 0,
    animate: Annotated[bool, flag(
        "--animate", help="Also write flight.gif (group over the map, particle cloud).")] = False,
) -> None:
    """Fly one trial; write summary.json, config.toml, timeseries.nc and plots into --out.

    With no arguments: a short demonstration (4 UAVs, 5 minutes) on the synthetic map.
    """
    from coopnav.config import resolve_config
    from coopnav.metrics import summarize
    from coopnav.montecarlo._engine import MAX_SEED
    from coopnav.provenance import Invocation
    from coopnav.results import write_run
    from coopnav.simulation import run_trial
    from coopnav.world import load_navigation_map, map_notes

    if out.exists() and not out.is_dir():
        raise CoopnavError(f"--out {out}: exists and is not a folder")
    if not 0 <= seed <= MAX_SEED:
        raise CoopnavError(f"--seed {seed}: must be between 0 and {MAX_SEED}")
    invocation = Invocation()
    if preset is None and config_file is None:
        preset = "demo"
    if animate:
        overrides = [*(overrides or []), "output.animate=true",
                     f"output.particle_snapshots={ANIMATION_FRAMES}"]
    config = resolve_config(config_file, preset, overrides)
    navigation_map = load_navigation_map(config.map)
    notes = map_notes(config, navigation_map)

    def show(bar: Any, task: Any, k: int, n: int) -> None:
        # The map's note at the start, once the flight's checks have passed: a user error
        # stays one line.
        while notes:
            typer.echo(notes.pop(0), err=True)
        bar.update(task, completed=k, total=n)

    with interruptible() as caught:
        try:
            with progress_display() as bar:
                task = bar.add_task("flying (steps)", total=None)
                record = run_trial(config, seed, navigation_map,
                                   progress=functools.partial(show, bar, task))
        except KeyboardInterrupt:
            # A trial is written when it ends: what --out held stays as it was.
            typer.echo(f"coopnav: stopped by {caught.name} during the flight: nothing written "
                       f"to {out}; rerun with: {invocation.command}", err=True)
            raise typer.Exit(caught.exit_code) from None
    summary = summarize(record)
    if summary["readings_missing_s"] > 0:
        typer.echo(f"the tracked UAV flew {summary['readings_missing_s']:g} s of "
                   f"{config.scenario.duration_s:g} without a magnetometer reading (a map hole, "
                   "off the map, a dropout): no map information then", err=True)
    written = write_run(record, summary, navigation_map, out)
    invocation.record(out, seed=seed)
    shown = {k: v for k, v in summary.items() if k not in ("config", "error_reported_at")}
    print_table(shown)
    typer.echo(f"outputs in {out}/: {', '.join(p.name for p in written)}")


def _show_steps(bar: Any, task: Any, k: int, n: int) -> None:
    bar.update(task, completed=k, total=n)


@app.command("bound", cls=Command)
@user_errors
def bound(
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    seed: Annotated[int, typer.Option(
        help="Root seed; trial i flies child i of it, as in coopnav mc.")] = 0,
    trials: Annotated[int, typer.Option(
        "--trials", help="Flights to average the bound over (mean and std).")] = 1,
    as_json: Annotated[bool, flag("--json", help="Print JSON.")] = False,
) -> None:
    """The accuracy bound of a scenario, flown without its filters.

    The group's posterior Cramer-Rao bound (docs/method.md section 10), for quick what-if
    studies (how much a schedule, a map, a group size buys) at a fraction of a trial's cost.

    Only the truth and the measurements are flown, with estimator = dead-reckoning: no
    particle filter runs. The controller then steers on dead reckoning, not on the filters'
    estimates, so the flight drifts off its lanes as dead reckoning does and the bound is that
    of a nearby flight, not of the filtered trial's own. The bound is that of the scenario as
    given (its sensors, schedule, map and offsets). Prints the tracked UAV's bound averaged
    over time (crlb_drms_m), over the UAVs still flying (crlb_drms_all_m), at the end
    (crlb_final_m), its dead reckoning's mean error for context, and the seconds taken.

    Trial i flies child i of --seed, the seed coopnav mc --seed gives its trial i (not the
    seed coopnav run --seed flies); with --trials K > 1 each value is the mean over the K
    flights and KEY_std their std (ddof 1). With neither --config nor --preset: the demo
    (4 UAVs, 5 minutes) on the synthetic map.
    """
    import numpy as np

    from coopnav.bounds import FLIGHT_BOUND_KEYS, flight_bound
    from coopnav.config import resolve_config
    from coopnav.montecarlo._engine import MAX_SEED, MAX_TRIALS, trial_seeds
    from coopnav.world import load_navigation_map

    if not 1 <= trials <= MAX_TRIALS:
        raise CoopnavError(f"--trials {trials}: must be between 1 and {MAX_TRIALS:,}")
    if not 0 <= seed <= MAX_SEED:
        raise CoopnavError(f"--seed {seed}: must be between 0 and {MAX_SEED}")
    if preset is None and config_file is None:
        preset = "demo"
    config = resolve_config(config_file, preset, overrides)
    navigation_map = load_navigation_map(config.map)
    summaries = []
    with progress_display() as bar:
        for i, child in enumerate(trial_seeds(seed, trials)):
            # A task per flight: its time left is that of the flight.
            task = bar.add_task(f"flying {i + 1}/{trials}", total=None)
            flown = flight_bound(config, child, navigation_map,
                                 progress=functools.partial(_show_steps, bar, task))
            bar.update(task, visible=False)
            summaries.append(flown.summary())
    shown: dict[str, Any] = {"trials": trials, "seed": seed,
                             "n_uavs": summaries[0]["n_uavs"],
                             "duration_s": summaries[0]["duration_s"]}
    for key in FLIGHT_BOUND_KEYS:
        values = np.array([s[key] for s in summaries], dtype=np.float64)
        shown[key] = float(values.mean())
        if trials > 1:
            shown[f"{key}_std"] = float(values.std(ddof=1))
    (print_json if as_json else print_table)(shown)

