"""The ``coopnav`` command line: thin wrappers around the Python API."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, TypeVar

import typer

from coopnav import _environment
from coopnav._cli_progress import Interruption, interruptible, progress_display
from coopnav.errors import CoopnavError

if TYPE_CHECKING:
    from coopnav.montecarlo import Backend, BatchResult
    from coopnav.provenance import Invocation

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_show_locals=False,
                  help="Cooperative navigation of UAV groups without GNSS.")
map_app = typer.Typer(no_args_is_help=True, help="Magnetic anomaly maps: inspect, plot, "
                      "continue, synthesize, grid.")
app.add_typer(map_app, name="map")

_state = {"debug": False}
#: The installed distribution, whose version ``coopnav --version`` prints.
DISTRIBUTION = "coopnav"
#: Frames of ``coopnav run --animate``.
ANIMATION_FRAMES = 60
F = TypeVar("F", bound=Callable[..., Any])


def _print_version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"coopnav {version(DISTRIBUTION)}")
        raise typer.Exit()


def _flag(*names: str, **options: Any) -> Any:
    """A boolean option given bare (``--json``): shown in --help without a value, since it
    takes none."""
    return typer.Option(*names, metavar="", **options)


#: The options that choose a scenario, shared by the commands that fly one.
ConfigFileOpt = Annotated[Path | None, typer.Option(
    "--config", help="Scenario file (.toml, .yaml).")]
PresetOpt = Annotated[str | None, typer.Option(
    "--preset", help="Named baseline: paper, demo (the default without --config).")]
OverridesOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="KEY=VALUE override (TOML value), repeatable.")]


@app.callback()
def _main(
    debug: Annotated[bool, _flag("--debug", help="Show tracebacks of user errors.")] = False,
    _version: Annotated[bool, _flag(
        "--version", callback=_print_version, is_eager=True,
        help="Print the installed version and exit.")] = False,
) -> None:
    # Before any command imports numba; its Monte Carlo workers inherit the settings.
    _environment.apply()
    _state["debug"] = debug


def user_errors(command: F) -> F:
    """Report a :class:`CoopnavError` as one line on stderr and exit with status 2."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except CoopnavError as err:
            if _state["debug"]:
                raise
            typer.echo(f"coopnav: error: {err}", err=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]


def _output_path(path: Path, suffixes: tuple[str, ...]) -> Path:
    if path.suffix.lower() not in suffixes:
        raise CoopnavError(f"{path}: output must end in {' or '.join(suffixes)}")
    if not path.parent.is_dir():
        raise CoopnavError(f"{path}: folder {path.parent} does not exist; create it first")
    return path


def _print_json(data: dict[str, Any]) -> None:
    typer.echo(json.dumps(data, indent=2, default=str))


def _print_table(data: dict[str, Any]) -> None:
    width = max(map(len, data))
    for key, value in data.items():
        shown = f"{value:.6g}" if isinstance(value, float) else value
        typer.echo(f"{key:<{width}}  {shown}")


@app.command("run")
@user_errors
def run(
    out: Annotated[Path, typer.Option("--out", help="Folder for the run's files.")] = Path(
        "coopnav-run"),
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    seed: Annotated[int, typer.Option(help="Trial seed.")] = 0,
    animate: Annotated[bool, _flag(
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
    with progress_display() as bar:
        task = bar.add_task("flying (steps)", total=None)
        record = run_trial(config, seed, navigation_map,
                           progress=lambda k, n: bar.update(task, completed=k, total=n))
    # After the flight, whose checks come first: an error stays one line.
    for note in map_notes(config, navigation_map):
        typer.echo(note, err=True)
    summary = summarize(record)
    written = write_run(record, summary, navigation_map, out)
    invocation.record(out, seed=seed)
    shown = {k: v for k, v in summary.items() if k not in ("config", "error_reported_at")}
    _print_table(shown)
    typer.echo(f"outputs in {out}/: {', '.join(p.name for p in written)}")


def _show_steps(bar: Any, task: Any, k: int, n: int) -> None:
    bar.update(task, completed=k, total=n)


@app.command("bound")
@user_errors
def bound(
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    seed: Annotated[int, typer.Option(
        help="Root seed; trial i flies child i of it, as in coopnav mc.")] = 0,
    trials: Annotated[int, typer.Option(
        "--trials", help="Flights to average the bound over (mean and std).")] = 1,
    as_json: Annotated[bool, _flag("--json", help="Print JSON.")] = False,
) -> None:
    """The accuracy bound of a scenario without its filters: the group's posterior
    Cramer-Rao bound (docs/method.md section 10), for quick what-if studies (how much a
    schedule, a map, a group size buys) at a fraction of a trial's cost.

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
    (_print_json if as_json else _print_table)(shown)


RootSeedOpt = Annotated[int, typer.Option("--seed", help="Root seed; trial i flies child i of it.")]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="Local worker processes (default: one per core).")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Dask scheduler address (tcp://HOST:PORT) to run the trials on.")]
ClusterOpt = Annotated[str | None, typer.Option(
    "--cluster", help="'local': start a Dask LocalCluster of --workers processes.")]


def _backend(workers: int | None, scheduler: str | None, cluster: str | None) -> Backend:
    """The trial backend the --workers / --scheduler / --cluster options ask for."""
    from coopnav.montecarlo import Backend

    if cluster not in (None, "local"):
        raise CoopnavError(f"--cluster {cluster!r}: only 'local' is known")
    if scheduler is not None and workers is not None:
        raise CoopnavError("--workers and --scheduler exclude each other; the scheduler's "
                           "cluster has its own workers")
    return Backend(workers=workers, scheduler=scheduler, local_cluster=cluster == "local")


def _batch_line(result: BatchResult, trials: int) -> str:
    """What ``coopnav mc`` did and what its folder holds, in numbers that add up."""
    summary = result.summary
    held = (f"{summary['trials_done']} done, {summary['trials_failed']} failed in "
            f"{result.folder}/")
    beyond = result.on_disk - trials
    if beyond <= 0:
        return f"{result.ran} trials run, {result.skipped} on disk already; {held}"
    if result.ran == 0:
        return (f"{result.on_disk} trials on disk, {trials} asked: nothing to run; the folder's "
                f"summary covers {result.on_disk}: {held}")
    return (f"{result.ran} trials run, {result.skipped} on disk already, of {trials} asked; the "
            f"folder's summary covers all {result.on_disk} on disk: {held}")


def _stopped(invocation: Invocation, caught: Interruption, folders: list[Path],
             result: BatchResult | None, **extra: Any) -> NoReturn:
    """Report a batch stopped by a signal in one line on stderr: what is saved and the
    command that resumes; add the interruption to the folders' history; exit 128 + signal."""
    for folder in folders:
        if folder.is_dir():
            invocation.record(folder, interrupted=caught.name, **extra)
    if result is None:
        saved = "no batch was under way; what is on disk stays"
    else:
        summary = result.summary
        saved = (f"{result.on_disk} trials on disk in {result.folder}/ ({summary['trials_done']}"
                 f" done, {summary['trials_failed']} failed, {result.ran} of them flown now); "
                 "trials.parquet and summary.json cover them")
    typer.echo(f"coopnav: stopped by {caught.name}: {saved}; resume with: "
               f"{invocation.command}", err=True)
    raise typer.Exit(caught.exit_code)


@app.command("mc")
@user_errors
def mc(
    trials: Annotated[int, typer.Option("--trials", help="Number of trials.")],
    out: Annotated[Path, typer.Option("--out", help="Folder of the batch (resumed if it "
                                      "holds the same batch).")],
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    seed: RootSeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    cluster: ClusterOpt = None,
    timeseries: Annotated[bool, _flag(
        "--timeseries", help="Also write each trial's time series as "
        "OUT/timeseries/trial-NNNNNN.nc, for the trials flown in this call (the workers write "
        "them: on a Dask cluster OUT must be on a filesystem every worker sees).")] = False,
) -> None:
    """Fly a Monte Carlo batch; write trials.parquet (one row per trial) and summary.json.

    A rerun with the same --out, config and seed resumes: finished trials are skipped, with
    or without --timeseries.
    """

    from coopnav.config import resolve_config
    from coopnav.montecarlo import BatchProgress, run_batch, worker_session
    from coopnav.montecarlo._engine import BatchInterrupted
    from coopnav.provenance import Invocation

    invocation = Invocation()
    if preset is None and config_file is None:
        preset = "demo"
    config = resolve_config(config_file, preset, overrides)
    chosen = _backend(workers, scheduler, cluster)
    with interruptible() as caught:
        try:
            # The scheduler is reached before the batch folder is made: a bad address leaves
            # nothing.
            with worker_session(chosen) as backend, progress_display(trials=True) as bar:
                tasks: list[Any] = []

                def show(state: BatchProgress) -> None:
                    # Added at the first call, with the trials on disk already: the time
                    # left is that of the trials still to fly.
                    if not tasks:
                        tasks.append(bar.add_task(f"trials ({backend.describe()})",
                                                  total=trials, completed=state.done,
                                                  failed=state.failed))
                    bar.update(tasks[0], completed=state.done, failed=state.failed)

                result = run_batch(config, trials, out, seed, backend, progress=show,
                                   timeseries=timeseries)
        except BatchInterrupted as stop:
            _stopped(invocation, caught, [out], stop.result, trials=trials, ran=stop.result.ran,
                     backend=chosen.describe())
        except KeyboardInterrupt:
            _stopped(invocation, caught, [out], None, trials=trials, ran=0,
                     backend=chosen.describe())
    invocation.record(out, trials=trials, ran=result.ran, backend=backend.describe())
    summary = result.summary
    typer.echo(_batch_line(result, trials))
    _print_table({name: stats["mean"] for name, stats in summary["metrics"].items()
                  if stats["mean"] is not None})
    if summary["trials_failed"]:
        typer.echo(f"see the error column of {result.folder / 'trials.parquet'} for the "
                   "failed trials", err=True)


@app.command("reproduce")
@user_errors
def reproduce(
    name: Annotated[str | None, typer.Argument(
        help="Study name (see --list), or 'all' for every study.")] = None,
    list_studies: Annotated[bool, _flag(
        "--list", help="Print the study names with their descriptions.")] = False,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Folder of the study: one batch folder per case (resumed), tables, "
        "figures; with 'all', one such folder per study.")] = None,
    trials: Annotated[int, typer.Option("--trials", help="Trials per case (paper: 200).")] = 200,
    duration: Annotated[float | None, typer.Option(
        "--duration", help="Flight time, s (default: the paper's).")] = None,
    particles: Annotated[int | None, typer.Option(
        "--particles", help="Particles per filter (default: the paper's).")] = None,
    overrides: Annotated[list[str] | None, typer.Option(
        "--set", help="KEY=VALUE override of every case (TOML value), repeatable; the "
        "case's own settings win.")] = None,
    cases: Annotated[list[str] | None, typer.Option(
        "--case", help="Run only this case label (see the study's table), repeatable; "
        "default: every case.")] = None,
    seed: RootSeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    cluster: ClusterOpt = None,
) -> None:
    """Reproduce the paper's studies; write each case's batch, table.md/table.csv and figures.

    A rerun with the same --out resumes every case: finished trials are skipped.
    """

    from coopnav.experiments import ALL, STUDIES, get_study, run_study
    from coopnav.montecarlo import BatchProgress, worker_session
    from coopnav.montecarlo._engine import BatchInterrupted
    from coopnav.provenance import Invocation

    invocation = Invocation()
    if list_studies:
        width = max(map(len, STUDIES))
        for study_name, known in STUDIES.items():
            typer.echo(f"{study_name:<{width}}  {known.description}")
        typer.echo(f"{ALL:<{width}}  every study above, each in its own folder under --out")
        return
    if name is None:
        raise CoopnavError(f"name a study; studies: {', '.join(STUDIES)}, {ALL}")
    studies = list(STUDIES.values()) if name == ALL else [get_study(name)]
    if name == ALL and cases:
        raise CoopnavError("--case names a case of one study; it cannot go with 'all'")
    if out is None:
        raise CoopnavError("--out DIR is required")
    if out.exists() and not out.is_dir():
        raise CoopnavError(f"--out {out}: exists and is not a folder")
    chosen = _backend(workers, scheduler, cluster)
    ran = 0
    tasks: dict[tuple[str, str], Any] = {}
    # The folders an interruption is recorded in: the study's, and with 'all' the top one.
    folders = [out] if name == ALL else []
    with interruptible() as caught:
        try:
            with progress_display(trials=True) as bar, worker_session(chosen) as backend:
                for study in studies:

                    def show(label: str, state: BatchProgress,
                             study_name: str = study.name) -> None:
                        key = (study_name, label)
                        if key not in tasks:
                            tasks[key] = bar.add_task(
                                f"{study_name} {label} ({backend.describe()})",
                                total=state.total, completed=state.done,
                                failed=state.failed)
                        bar.update(tasks[key], completed=state.done, failed=state.failed)

                    folder = out / study.name if name == ALL else out
                    folders.insert(0, folder)
                    result = run_study(study, trials, folder, seed, backend,
                                       duration_s=duration, particles=particles, progress=show,
                                       overrides=overrides or (), cases=cases or None)
                    ran += result.ran
                    done = sum(s["trials_done"] for s in result.summaries.values())
                    failed = sum(s["trials_failed"] for s in result.summaries.values())
                    typer.echo(f"{study.name}: {len(result.batches)} cases, {result.ran} trials "
                               f"run; {done} done, {failed} failed in {folder}/")
                    for path in result.written:
                        typer.echo(f"wrote {path}")
                    invocation.record(folder, trials=trials, ran=result.ran,
                                      backend=backend.describe())
                    folders.pop(0)
        except BatchInterrupted as stop:
            _stopped(invocation, caught, folders, stop.result, trials=trials,
                     backend=chosen.describe(), case=str(stop.result.folder))
        except KeyboardInterrupt:
            _stopped(invocation, caught, folders, None, trials=trials,
                     backend=chosen.describe())
    if name == ALL:
        invocation.record(out, trials=trials, ran=ran, backend=backend.describe())


@app.command("report")
@user_errors
def report(
    folder: Annotated[Path, typer.Argument(
        metavar="DIR", help="Folder written by coopnav run, mc or reproduce.")],
) -> None:
    """Write DIR/report.html (self-contained) and DIR/report.md: the key results first, then
    tables, figures, comparison with the paper, time taken, the command that repeats the
    folder, and the config."""
    from coopnav.report import write_report

    for path in write_report(folder):
        typer.echo(f"wrote {path}")


@app.command("bench")
@user_errors
def bench(
    as_json: Annotated[bool, _flag("--json", help="Print JSON.")] = False,
    quick: Annotated[bool, _flag(
        "--quick", help="The reduced set for CI, under a minute; targets not judged.")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Also write the JSON here.")] = None,
    only: Annotated[str | None, typer.Option(
        "--only", help="Comma list of parts: kernel, interp, filter, offsets, ekf, floor, "
        "trials, bound, loaded, breakdown, mc, startup (default: all).")] = None,
) -> None:
    """Measure the kernels, filter steps, trials, Monte Carlo throughput and start-up, each
    against a reference of the same run; report the targets met (progress on stderr)."""
    from coopnav.atomic import write_text
    from coopnav.bench import format_table, parse_parts, run_bench

    out_path = None if out is None else _output_path(out, (".json",))
    result = run_bench(quick=quick, parts=parse_parts(only),
                       log=lambda line: typer.echo(line, err=True))
    text = json.dumps(result, indent=2)
    if out_path is not None:
        write_text(out_path, text + "\n")
    typer.echo(text if as_json else format_table(result))


PathArg = Annotated[Path | None, typer.Argument(
    help="Map file or MagNav CSV folder; omitted: the synthetic default map.")]
FormatOpt = Annotated[str | None, typer.Option("--format", help="Force the file format.")]
AltitudeOpt = Annotated[float | None, typer.Option(
    "--altitude-m", help="Grid altitude above ground (m) when the file gives none.")]


@map_app.command("info")
@user_errors
def map_info(
    path: PathArg = None,
    as_json: Annotated[bool, _flag("--json", help="Print JSON.")] = False,
    file_format: FormatOpt = None,
) -> None:
    """Size, spacing, altitude, value statistics and provenance of a map."""
    from coopnav.maps import default_map, read_grid

    stats = default_map().stats() if path is None else read_grid(path, file_format).stats()
    (_print_json if as_json else _print_table)(stats)


#: File name of ``coopnav map show`` (in the folder that --out names, or here).
MAP_PNG = "map.png"


@map_app.command("show")
@user_errors
def map_show(
    path: PathArg = None,
    out: Annotated[Path, typer.Option(
        "--out", help="PNG file to write, or a folder to write map.png into.")] = Path(
        MAP_PNG),
    file_format: FormatOpt = None,
    altitude_m: AltitudeOpt = None,
) -> None:
    """Plot a map in km with a colour bar in nT."""
    from coopnav.maps import default_map, load_map
    from coopnav.plots import plot_map, save_figure

    out = _output_path(out / MAP_PNG if out.is_dir() else out, (".png",))
    magnetic_map = default_map() if path is None else load_map(path, file_format,
                                                               altitude_m=altitude_m)
    save_figure(plot_map(magnetic_map), out)
    typer.echo(f"wrote {out} ({magnetic_map.nx} x {magnetic_map.ny} nodes, "
               f"{magnetic_map.dx_m:g} m spacing, {magnetic_map.altitude_m:g} m altitude)")


@map_app.command("upward")
@user_errors
def map_upward(
    path: Annotated[Path, typer.Argument(help="Map file to continue.")],
    out: Annotated[Path, typer.Argument(help="netCDF file to write.")],
    by: Annotated[float | None, typer.Option("--by", help="Height step (m).")] = None,
    to: Annotated[float | None, typer.Option("--to", help="Target altitude (m).")] = None,
    pad: Annotated[str, typer.Option("--pad", help="none, zero, edge or reflect.")] = "reflect",
    fill: Annotated[bool, _flag("--fill", help="Fill NaN holes first.")] = False,
    file_format: FormatOpt = None,
    altitude_m: AltitudeOpt = None,
) -> None:
    """Continue a map upward (exp(-|k| dz)), keeping the input's own grid."""
    from coopnav.atomic import write_dataset
    from coopnav.maps import read_grid
    from coopnav.maps._fill import fill_holes
    from coopnav.maps._upward import continuation_height, upward_continue

    out = _output_path(out, (".nc",))
    grid = read_grid(path, file_format)
    altitude = grid.altitude_m if altitude_m is None else altitude_m
    if altitude is None:
        raise CoopnavError(f"{path}: the file gives no grid altitude; pass --altitude-m")
    dz = continuation_height(altitude, by, to, where=str(path))
    values = fill_holes(grid.values) if fill else grid.values
    dx, dy = grid.spacing_m
    continued = upward_continue(values, dx, dy, dz, pad, where=str(path))
    history = f"upward continued by {dz:g} m from {altitude:g} m (pad={pad}) by coopnav"
    result = grid.with_values(continued, altitude_m=altitude + dz,
                              attrs={**grid.attrs, "history": history})
    write_dataset(result.to_dataset(), out)
    typer.echo(f"wrote {out}: {grid.values.shape[1]} x {grid.values.shape[0]} nodes at "
               f"{altitude + dz:g} m")


@map_app.command("synth")
@user_errors
def map_synth(
    out: Annotated[Path, typer.Argument(help="netCDF file to write.")],
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    width_km: Annotated[float, typer.Option(help="East extent (km).")] = 300.0,
    height_km: Annotated[float, typer.Option(help="North extent (km).")] = 80.0,
    spacing_m: Annotated[float, typer.Option(help="Grid spacing (m).")] = 200.0,
    std_nt: Annotated[float, typer.Option(help="Field std at 305 m (nT).")] = 200.0,
    altitude_m: Annotated[float, typer.Option(help="Grid altitude (m).")] = 305.0,
    beta: Annotated[float, typer.Option(help="Spectral exponent of k^-beta.")] = 2.6,
    depth_m: Annotated[float, typer.Option(help="Effective source depth h (m).")] = 1700.0,
) -> None:
    """A seeded synthetic crustal anomaly map, P(k) ~ k^-beta exp(-2 k h)."""
    from coopnav.maps import synthetic_map

    out = _output_path(out, (".nc",))
    magnetic_map = synthetic_map(seed=seed, width_km=width_km, height_km=height_km,
                                 spacing_m=spacing_m, std_nt=std_nt, altitude_m=altitude_m,
                                 beta=beta, depth_m=depth_m)
    magnetic_map.to_netcdf(out)
    typer.echo(f"wrote {out}: {magnetic_map.nx} x {magnetic_map.ny} nodes, "
               f"std {magnetic_map.stats()['std_nt']:.1f} nT at {altitude_m:g} m")


def _parse_region(text: str) -> tuple[float, float, float, float]:
    try:
        lon0, lon1, lat0, lat1 = (float(v) for v in text.split(","))
    except ValueError:
        raise CoopnavError(f"--region {text!r}: expected LON0,LON1,LAT0,LAT1 in degrees") from None
    return lon0, lon1, lat0, lat1


@map_app.command("grid")
@user_errors
def map_grid(
    survey: Annotated[Path, typer.Argument(help="Survey CSV (lon, lat, height, anomaly).")],
    out: Annotated[Path, typer.Argument(help="netCDF file to write.")],
    region: Annotated[str, typer.Option(help="LON0,LON1,LAT0,LAT1 in degrees.")],
    spacing: Annotated[float, typer.Option(help="Grid spacing (m).")] = 500.0,
    altitude: Annotated[float, typer.Option(help="Grid altitude (m).")] = 305.0,
    max_distance: Annotated[float | None, typer.Option(
        help="Blank nodes farther than this from any survey point (m).")] = None,
    as_json: Annotated[bool, _flag("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Grid scattered survey points with equivalent sources; report the hold-out R^2."""
    from coopnav.maps import grid_survey, read_survey

    out = _output_path(out, (".nc",))
    result = grid_survey(read_survey(survey), region=_parse_region(region), spacing_m=spacing,
                         altitude_m=altitude, max_distance_m=max_distance,
                         source=str(survey))
    result.map.to_netcdf(out)
    report = {"out": str(out), **result.report()}
    (_print_json if as_json else _print_table)(report)



comms_app = typer.Typer(no_args_is_help=True, help="Pairwise communication: schedules, "
                        "propagation rounds, lag and radio load.")
app.add_typer(comms_app, name="comms")

_TABLE_COLUMNS = (
    ("n", "n"), ("schedule", "schedule"), ("rounds", "rounds"), ("by_phase", "rounds_by_phase"),
    ("bound", "paper_bound"), ("lag_max", "lag_steps_max"), ("lag_mean", "lag_steps_mean"),
    ("lag_p95", "lag_steps_p95"), ("bytes", "bytes_per_exchange"),
    ("bytes_max", "bytes_per_exchange_max"), ("measured", "measured_pairs"),
    ("unmeasured", "unmeasured_pairs"),
)


#: Largest group in ``comms table``: the config's largest (``scenario.n_uavs``).
MAX_TABLE_SIZE = 1024
#: Most steps ``comms table --steps`` simulates per size and schedule.
MAX_TABLE_STEPS = 1_000_000


def _parse_sizes(text: str) -> list[int]:
    """``"2-20"``, ``"8"`` or ``"4,8,16"`` (items may be ranges) -> sorted group sizes."""
    sizes: set[int] = set()
    try:
        for item in text.split(","):
            low, _, high = item.strip().partition("-")
            first, last = int(low), int(high or low)
            if not 1 <= first <= last <= MAX_TABLE_SIZE:
                raise ValueError
            sizes.update(range(first, last + 1))
    except ValueError:
        raise CoopnavError(f"--sizes {text!r}: expected N, A-B or a comma list of them, "
                           f"with 1 <= A <= B <= {MAX_TABLE_SIZE}") from None
    return sorted(sizes)


def _print_rows(rows: list[dict[str, Any]]) -> None:
    def shown(value: Any) -> str:
        if isinstance(value, list):
            return ",".join(map(str, value))
        return f"{value:.6g}" if isinstance(value, float) else str(value)

    cells = [[shown(row[key]) for _, key in _TABLE_COLUMNS] for row in rows]
    widths = [max(len(title), *(len(c[i]) for c in cells))
              for i, (title, _) in enumerate(_TABLE_COLUMNS)]
    typer.echo("  ".join(f"{t:>{w}}" for (t, _), w in zip(_TABLE_COLUMNS, widths, strict=True)))
    for row_cells in cells:
        typer.echo("  ".join(f"{c:>{w}}" for c, w in zip(row_cells, widths, strict=True)))


@comms_app.command("table")
@user_errors
def comms_table(
    sizes: Annotated[str, typer.Option("--sizes", help="Group sizes: N, A-B or a comma list.")]
    = "2-20",
    schedule: Annotated[str, typer.Option("--schedule", help="paper, knodel, full or all.")]
    = "paper",
    loss: Annotated[float, typer.Option("--loss", help="Link failure probability per "
                                        "step, in [0, 1).")] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the link failures.")] = 0,
    steps: Annotated[int | None, typer.Option(help="Steps measured (default: 20 cycles "
                                              "without loss, 5000 with).")] = None,
    as_json: Annotated[bool, _flag("--json", help="Print JSON.")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="PNG of rounds against N.")]
    = None,
) -> None:
    """Per group size: worst-phase rounds, measured lag, pairs ranged and bytes per exchange."""
    import numpy as np

    from coopnav.comms import SCHEDULE_NAMES, make_schedule, schedule_report

    names = [n for n in SCHEDULE_NAMES if n != "custom"] if schedule == "all" else [schedule]
    if schedule == "custom" or schedule not in (*SCHEDULE_NAMES, "all"):
        raise CoopnavError(f"--schedule {schedule!r}: choose paper, knodel, full or all "
                           "(custom schedules come from a config file)")
    if not 0.0 <= loss < 1.0:
        raise CoopnavError(f"--loss {loss:g}: a link failure probability must be in [0, 1)")
    if steps is not None and not 1 <= steps <= MAX_TABLE_STEPS:
        raise CoopnavError(f"--steps {steps}: must be between 1 and {MAX_TABLE_STEPS:,}")
    if seed < 0:
        raise CoopnavError(f"--seed {seed}: must be >= 0")
    out = None if plot is None else _output_path(plot, (".png",))
    rows = [
        schedule_report(make_schedule(name, n), loss=loss, steps=steps,
                        rng=np.random.default_rng([seed, n, SCHEDULE_NAMES.index(name)]))
        for n in _parse_sizes(sizes) for name in names
    ]
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
    else:
        _print_rows(rows)
    if out is not None:
        from coopnav.plots import plot_comms_rounds, save_figure

        save_figure(plot_comms_rounds(rows), out)
        if not as_json:
            typer.echo(f"wrote {out}")


config_app = typer.Typer(no_args_is_help=True, help="Scenario configs: the resolved keys, "
                         "the schema.")
app.add_typer(config_app, name="config")

#: Columns of ``coopnav config show``.
CONFIG_COLUMNS = ("key", "value", "default", "unit", "description")


@config_app.command("show")
@user_errors
def config_show(
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    as_json: Annotated[bool, _flag("--json", help="Print JSON: a list of rows.")]
    = False,
) -> None:
    """The config that coopnav run would fly with these options: every key (dotted), its
    value, the model's default, its unit and what it means."""
    from coopnav._config_table import config_rows, shown
    from coopnav.config import resolve_config

    if preset is None and config_file is None:
        preset = "demo"
    rows = config_rows(resolve_config(config_file, preset, overrides))
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    cells = [[shown(row[column]) for column in CONFIG_COLUMNS] for row in rows]
    widths = [max(len(title), *(len(c[i]) for c in cells))
              for i, title in enumerate(CONFIG_COLUMNS)]
    for line in [list(CONFIG_COLUMNS), *cells]:
        typer.echo("  ".join(f"{c:<{w}}" for c, w in zip(line, widths, strict=True)).rstrip())


@config_app.command("schema")
def config_schema() -> None:
    """The JSON schema of a config file (types, bounds, defaults, descriptions)."""
    from coopnav.config import Config

    typer.echo(json.dumps(Config.model_json_schema(), indent=2))
