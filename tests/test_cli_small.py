"""Small promises of the command line: ``--version``, the missing Dask extra named in one
line, ``coopnav mc`` messages whose numbers add up, ``map show`` writing where it says."""

import sys
from importlib.metadata import version

import pytest

from cli_helpers import assert_user_error, run

#: A short dead-reckoning flight of two UAVs without the bound: a fraction of a second.
DEAD_RECKONING = ["estimator=dead-reckoning", "scenario.n_uavs=2", "scenario.duration_s=40",
                  "output.bound=false"]


def _mc(out, trials):
    overrides = [arg for setting in DEAD_RECKONING for arg in ("--set", setting)]
    result = run("mc", "--trials", trials, "--workers", 1, "--out", out, *overrides)
    assert result.exit_code == 0, result.output
    return result.stdout.splitlines()[0]


def test_version_is_the_installed_distributions():
    result = run("--version")
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"coopnav {version('coopnav')}"


@pytest.mark.parametrize("backend", [["--cluster", "local"],
                                     ["--scheduler", "tcp://127.0.0.1:8786"]])
def test_dask_options_without_the_dask_extra_name_it(tmp_path, monkeypatch, backend):
    # None in sys.modules: the import fails as it does where distributed is not installed.
    monkeypatch.setitem(sys.modules, "distributed", None)
    out = tmp_path / "batch"
    result = run("mc", "--trials", 1, "--out", out, *backend)
    assert_user_error(result, backend[0], "pip install 'coopnav[dask]'")
    assert not out.exists()


def test_mc_says_what_the_folder_holds_and_what_was_asked(tmp_path):
    assert _mc(tmp_path, 3) == f"3 trials run, 0 on disk already; 3 done, 0 failed in {tmp_path}/"
    assert _mc(tmp_path, 2) == (f"3 trials on disk, 2 asked: nothing to run; the folder's "
                                f"summary covers 3: 3 done, 0 failed in {tmp_path}/")
    assert _mc(tmp_path, 3) == f"0 trials run, 3 on disk already; 3 done, 0 failed in {tmp_path}/"
    # Gone from the parts and the table (which would bring the part back): flown again.
    (tmp_path / "parts" / "trial-000000.parquet").unlink()
    (tmp_path / "trials.parquet").unlink()
    assert _mc(tmp_path, 1) == (f"1 trials run, 0 on disk already, of 1 asked; the folder's "
                                f"summary covers all 3 on disk: 3 done, 0 failed in "
                                f"{tmp_path}/")


def test_map_show_writes_where_it_says(tmp_path):
    result = run("map", "show", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(f"wrote {tmp_path / 'map.png'} (")
    assert (tmp_path / "map.png").read_bytes().startswith(b"\x89PNG")
    named = tmp_path / "field.png"
    result = run("map", "show", "--out", named)
    assert result.stdout.startswith(f"wrote {named} (") and named.is_file()


def test_no_help_shows_a_value_for_a_flag():
    """A flag takes no value, so no --help may show one (``--animate <bool>`` made users type
    ``--animate true``, which is refused)."""
    import typer.main

    from coopnav.cli import app

    # typer carries its own click: its classes are told by what they have, not by isinstance.
    def commands(group, path):
        for name, command in group.commands.items():
            yield [*path, name], command
            if hasattr(command, "commands"):
                yield from commands(command, [*path, name])

    root = typer.main.get_command(app)
    checked = 0
    for path, command in [([], root), *commands(root, [])]:
        for param in command.params:
            if getattr(param, "is_flag", False):
                assert param.metavar == "", (path, param.name)
                checked += 1
    assert checked >= 10


def test_every_help_page_shows_its_flags_and_help_without_a_value():
    import typer.main

    from coopnav.cli import app

    def paths(group, path):
        for name, command in group.commands.items():
            yield [*path, name]
            if hasattr(command, "commands"):
                yield from paths(command, [*path, name])

    pages = [[], *paths(typer.main.get_command(app), [])]
    assert len(pages) >= 15
    for path in pages:
        result = run(*path, "--help")
        assert result.exit_code == 0, (path, result.output)
        assert "--help " in result.stdout and "<bool>" not in result.stdout, path


def test_help_lists_the_commands_in_their_order():
    import typer.main

    from coopnav.cli import app

    assert typer.main.get_command(app).list_commands(None) == [
        "run", "bound", "mc", "reproduce", "report", "bench", "map", "comms", "config"]
