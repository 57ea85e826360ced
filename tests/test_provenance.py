"""history.jsonl records the code a command ran: the git commit of coopnav's source."""

import json
import subprocess
from pathlib import Path

import pytest

from coopnav import __version__, provenance
from coopnav.provenance import Invocation, code_version, read_history
from coopnav.report._sections import history_blocks

SOURCE = Path(provenance.__file__).resolve().parent


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(SOURCE), *args], capture_output=True, text=True,
                          check=True).stdout.strip()


def test_the_code_version_is_the_checkouts_commit():
    try:
        head = _git("rev-parse", "HEAD")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("coopnav's source is not a git checkout here")
    code = code_version()
    assert code is not None
    commit = code.removesuffix("-dirty").rsplit("-g", 1)[-1]
    assert _git("rev-parse", commit) == head
    assert code.endswith("-dirty") == bool(_git("status", "--porcelain", "--untracked-files=no"))


def test_without_git_the_code_version_is_unknown(monkeypatch):
    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    code_version.cache_clear()
    monkeypatch.setattr(subprocess, "run", no_git)
    try:
        assert code_version() is None
    finally:
        code_version.cache_clear()


def test_the_history_and_its_report_line_carry_the_code(tmp_path, monkeypatch):
    monkeypatch.setattr(provenance, "code_version", lambda: "0123456789ab")
    Invocation("coopnav mc --trials 2 --out x").record(tmp_path, trials=2)
    (entry,) = read_history(tmp_path)
    assert entry["code"] == "0123456789ab"
    assert json.loads((tmp_path / "history.jsonl").read_text())["command"].startswith("coopnav")
    (line,) = [block for block in history_blocks(tmp_path, 2, []) if hasattr(block, "items")]
    assert f"coopnav {__version__} (code 0123456789ab) on " in line.items[0]


def test_the_history_names_the_machine(tmp_path, monkeypatch):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: Test CPU @ 3.0GHz\n")
    monkeypatch.setattr(provenance, "CPUINFO", cpuinfo)
    monkeypatch.setattr(provenance.os, "sched_getaffinity", lambda pid: {0, 3, 5})
    Invocation("coopnav mc --trials 2 --out x").record(tmp_path)
    (entry,) = read_history(tmp_path)
    assert entry["machine"] == "Test CPU @ 3.0GHz, 3 cores"
    (line,) = [block for block in history_blocks(tmp_path, 2, []) if hasattr(block, "items")]
    assert f" on {entry['host']} (Test CPU @ 3.0GHz, 3 cores)): coopnav mc " in line.items[0]
