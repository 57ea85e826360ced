"""Helpers for tests that run the command line as a user does."""

import sys
from unittest.mock import patch

from typer.testing import CliRunner, Result

from coopnav.cli import app

runner = CliRunner()


def run(*args: object) -> Result:
    """Invoke ``coopnav ARGS...`` in-process, with ``sys.argv`` as the shell would set it
    (the commands record their own command line)."""
    argv = [str(a) for a in args]
    with patch.object(sys, "argv", ["coopnav", *argv]):
        return runner.invoke(app, argv)


def assert_user_error(result: Result, *fragments: str) -> None:
    """Exit status 2, exactly one stderr line, no traceback, containing every fragment."""
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0]
