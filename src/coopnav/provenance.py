"""How a result folder came to be: ``history.jsonl``, one line per command that wrote to it.

Each line holds the exact command, when it started and ended, how long it took, the coopnav
version (and the git commit of its source, when it runs from a checkout), the host and its
machine (CPU and cores), so a report can say how to repeat the folder, with which code, and
what it cost where.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from coopnav.atomic import write_text

HISTORY_FILE = "history.jsonl"
CPUINFO = Path("/proc/cpuinfo")


def command_line(argv: list[str] | None = None) -> str:
    """The command being run, as a shell line starting with ``coopnav``."""
    args = sys.argv[1:] if argv is None else argv
    return shlex.join(["coopnav", *args])


@functools.cache
def code_version() -> str | None:
    """The git commit of coopnav's source, ``git describe --always --dirty`` (``-dirty``:
    with changes not committed), when it runs from a git checkout; None otherwise (an
    installed wheel, no git)."""
    try:
        done = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "describe",
                               "--always", "--dirty", "--abbrev=12"],
                              capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def cpu_model(cpuinfo: Path | None = None) -> str:
    """The CPU's name: the first ``model name`` of ``cpuinfo`` (default :data:`CPUINFO`,
    Linux), else what :func:`platform.processor` says, else the machine type."""
    try:
        for line in (cpuinfo or CPUINFO).read_text(encoding="utf-8", errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> str:
    """The machine in a few words: its CPU and the cores this process may use."""
    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count())
    return f"{cpu_model()}, {cores} cores"


class Invocation:
    """One command writing into a folder: start it, then :meth:`record` it when done."""

    def __init__(self, command: str | None = None) -> None:
        self.command = command_line() if command is None else command
        self.started = datetime.now(UTC)
        self._clock = time.perf_counter()

    def record(self, folder: Path, **extra: Any) -> Path:
        """Append this invocation (and ``extra`` fields) to ``folder/history.jsonl``."""
        from coopnav import __version__

        entry = {
            "command": self.command,
            "started": self.started.isoformat(timespec="seconds"),
            "finished": datetime.now(UTC).isoformat(timespec="seconds"),
            "elapsed_s": round(time.perf_counter() - self._clock, 3),
            "coopnav_version": __version__,
            "code": code_version(),
            "host": platform.node(),
            "machine": machine(),
            **extra,
        }
        path = Path(folder) / HISTORY_FILE
        previous = path.read_text(encoding="utf-8") if path.is_file() else ""
        return write_text(path, previous + json.dumps(entry) + "\n")


def read_history(folder: Path) -> list[dict[str, Any]]:
    """The entries of ``folder/history.jsonl``, oldest first (none if there is no file)."""
    path = Path(folder) / HISTORY_FILE
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]
