"""The application every command is registered on, and what the commands share: the error
wrapper (one line, exit 2), flags, the scenario options, printing."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from typer.core import TyperCommand, TyperGroup

from coopnav import _environment
from coopnav.errors import CoopnavError


def _shown_bare(option: Any) -> Any:
    """The help option, shown without a value: it takes none (typer shows ``<bool>``)."""
    if option is not None:
        option.metavar = ""
    return option


class Command(TyperCommand):
    """A command whose ``--help`` shows no value."""

    def get_help_option(self, ctx: Any) -> Any:
        return _shown_bare(super().get_help_option(ctx))


#: The order ``coopnav --help`` lists the commands in (the modules register them in any).
COMMAND_ORDER = ("run", "bound", "mc", "reproduce", "report", "bench", "map", "comms", "config")


class Group(TyperGroup):
    """A command group whose ``--help`` shows no value, as :class:`Command`, and lists its
    commands in :data:`COMMAND_ORDER`, then the rest as registered."""

    def get_help_option(self, ctx: Any) -> Any:
        return _shown_bare(super().get_help_option(ctx))

    def list_commands(self, ctx: Any) -> list[str]:
        names = super().list_commands(ctx)
        return sorted(names, key=lambda name: COMMAND_ORDER.index(name)
                      if name in COMMAND_ORDER else len(COMMAND_ORDER))


def typer_app(**options: Any) -> typer.Typer:
    """A command group of coopnav: no arguments print its help."""
    return typer.Typer(cls=Group, no_args_is_help=True, **options)


app = typer_app(add_completion=False, pretty_exceptions_show_locals=False,
                help="Cooperative navigation of UAV groups without GNSS.")

_state = {"debug": False}
#: The installed distribution, whose version ``coopnav --version`` prints.
DISTRIBUTION = "coopnav"
F = TypeVar("F", bound=Callable[..., Any])


def _print_version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"coopnav {version(DISTRIBUTION)}")
        raise typer.Exit()


def flag(*names: str, **options: Any) -> Any:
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
    debug: Annotated[bool, flag("--debug", help="Show tracebacks of user errors.")] = False,
    _version: Annotated[bool, flag(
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


def output_path(path: Path, suffixes: tuple[str, ...]) -> Path:
    if path.suffix.lower() not in suffixes:
        raise CoopnavError(f"{path}: output must end in {' or '.join(suffixes)}")
    if not path.parent.is_dir():
        raise CoopnavError(f"{path}: folder {path.parent} does not exist; create it first")
    return path


def print_json(data: dict[str, Any]) -> None:
    typer.echo(json.dumps(data, indent=2, default=str))


def print_table(data: dict[str, Any]) -> None:
    width = max(map(len, data))
    for key, value in data.items():
        shown = f"{value:.6g}" if isinstance(value, float) else value
        typer.echo(f"{key:<{width}}  {shown}")


