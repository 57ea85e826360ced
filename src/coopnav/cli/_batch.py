"""``coopnav mc`` (a Monte Carlo batch) and ``coopnav reproduce`` (the paper's studies):
the backend options, progress, and a stop by a signal that keeps what is done."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer

from coopnav.cli._app import (
    Command,
    ConfigFileOpt,
    OverridesOpt,
    PresetOpt,
    app,
    flag,
    print_table,
    user_errors,
)
from coopnav.cli._progress import Interruption, interruptible, progress_display
from coopnav.errors import CoopnavError

if TYPE_CHECKING:
    from coopnav.montecarlo import Backend, BatchResult
    from coopnav.provenance import Invocation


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


@app.command("mc", cls=Command)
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
    timeseries: Annotated[bool, flag(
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
    print_table({name: stats["mean"] for name, stats in summary["metrics"].items()
                  if stats["mean"] is not None})
    if summary["trials_failed"]:
        typer.echo(f"see the error column of {result.folder / 'trials.parquet'} for the "
                   "failed trials", err=True)


@app.command("reproduce", cls=Command)
@user_errors
def reproduce(
    name: Annotated[str | None, typer.Argument(
        help="Study name (see --list), or 'all' for every study.")] = None,
    list_studies: Annotated[bool, flag(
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


