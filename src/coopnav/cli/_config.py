"""``coopnav config``: the resolved keys of a scenario, and the schema of a config file."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from coopnav.cli._app import (
    Command,
    ConfigFileOpt,
    OverridesOpt,
    PresetOpt,
    app,
    flag,
    typer_app,
    user_errors,
)

config_app = typer_app(help="Scenario configs: the resolved keys, the schema.")
app.add_typer(config_app, name="config")



#: Columns of ``coopnav config show``.
CONFIG_COLUMNS = ("key", "value", "default", "unit", "description")


@config_app.command("show", cls=Command)
@user_errors
def config_show(
    config_file: ConfigFileOpt = None,
    preset: PresetOpt = None,
    overrides: OverridesOpt = None,
    as_json: Annotated[bool, flag("--json", help="Print JSON: a list of rows.")]
    = False,
) -> None:
    """The config that coopnav run would fly with these options: every key (dotted), its
    value, the model's default, its unit and what it means."""
    from coopnav.cli._config_table import config_rows, shown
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


@config_app.command("schema", cls=Command)
def config_schema() -> None:
    """The JSON schema of a config file (types, bounds, defaults, descriptions)."""
    from coopnav.config import Config

    typer.echo(json.dumps(Config.model_json_schema(), indent=2))
