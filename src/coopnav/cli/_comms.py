"""``coopnav comms table``: schedules, propagation rounds, lag and radio load per group size."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from coopnav.cli._app import Command, app, flag, output_path, typer_app, user_errors
from coopnav.errors import CoopnavError

comms_app = typer_app(help="Pairwise communication: schedules, propagation rounds, lag and "
                      "radio load.")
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


@comms_app.command("table", cls=Command)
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
    as_json: Annotated[bool, flag("--json", help="Print JSON.")] = False,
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
    out = None if plot is None else output_path(plot, (".png",))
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


