"""``coopnav report`` (a folder's report) and ``coopnav bench`` (the benchmark)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from coopnav.cli._app import Command, app, flag, output_path, user_errors


@app.command("report", cls=Command)
@user_errors
def report(
    folder: Annotated[Path, typer.Argument(
        metavar="DIR", help="Folder written by coopnav run, mc or reproduce.")],
    markdown: Annotated[Path | None, typer.Option(
        "--markdown", help="Write the Markdown report here instead of DIR/report.md, its "
        "links relative to where it lies.")] = None,
) -> None:
    """Write DIR/report.html (self-contained) and DIR/report.md of a folder's results.

    The key results first (after DIR/notes.md, when the folder has notes written by hand),
    then tables, figures, comparison with the paper, time taken, the command that repeats
    the folder, and the config."""
    from coopnav.report import write_report

    for path in write_report(folder, markdown):
        typer.echo(f"wrote {path}")


@app.command("bench", cls=Command)
@user_errors
def bench(
    as_json: Annotated[bool, flag("--json", help="Print JSON.")] = False,
    quick: Annotated[bool, flag(
        "--quick", help="The reduced set for CI, under a minute; targets not judged.")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Also write the JSON here.")] = None,
    only: Annotated[str | None, typer.Option(
        "--only", help="Comma list of parts: kernel, interp, filter, offsets, ekf, floor, "
        "trials, bound, loaded, breakdown, mc, startup (default: all).")] = None,
) -> None:
    """Measure coopnav's speed and report the targets met (progress on stderr).

    The kernels, filter steps, trials, Monte Carlo throughput and start-up, each against a
    reference of the same run."""
    from coopnav.atomic import write_text
    from coopnav.bench import format_table, parse_parts, run_bench

    out_path = None if out is None else output_path(out, (".json",))
    result = run_bench(quick=quick, parts=parse_parts(only),
                       log=lambda line: typer.echo(line, err=True))
    text = json.dumps(result, indent=2)
    if out_path is not None:
        write_text(out_path, text + "\n")
    typer.echo(text if as_json else format_table(result))


