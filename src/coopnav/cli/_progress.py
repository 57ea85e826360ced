"""Progress and interruption of the long commands (``coopnav run``, ``mc``, ``reproduce``):
a bar with the time left on a terminal, log lines on stderr elsewhere, and SIGTERM read as
Ctrl-C while a command runs."""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

#: A log line at least every this fraction of a task's total ...
LOG_EVERY_FRACTION = 0.1
#: ... or every this many seconds, whichever comes first.
LOG_EVERY_S = 30.0
#: Exit status of a command stopped by a signal: 128 + the signal's number (the shell's rule).
SIGNAL_EXIT_BASE = 128


def _clock_text(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def _count_text(count: float) -> str:
    return str(int(count)) if float(count).is_integer() else f"{count:g}"


@dataclass
class _LoggedTask:
    description: str
    total: float | None
    fields: dict[str, Any]
    #: When the task was added, and its count then: the rate counts what was done since
    #: (trials on disk already count as done, not toward the rate).
    started: float
    completed_at_start: float
    completed: float = 0.0
    logged_at: float = 0.0
    #: Tenths of the total done at the last line (-1: none yet).
    logged_step: int = -1


@dataclass
class ProgressLog:
    """Progress as lines on stderr, for a display that is not a terminal (a pipe, a log
    file): one when a task's total becomes known, then one at each :data:`LOG_EVERY_FRACTION`
    of the total passed or after :data:`LOG_EVERY_S` seconds, whichever first (so one at
    the end); each with the count, the elapsed time and the time left (ETA) at the rate so
    far.

    The subset of :class:`rich.progress.Progress` that the commands use: ``add_task`` and
    ``update``, as a context manager.
    """

    write: Callable[[str], None] = field(
        default=lambda line: print(line, file=sys.stderr, flush=True))
    clock: Callable[[], float] = time.monotonic
    tasks: list[_LoggedTask] = field(default_factory=list)

    def __enter__(self) -> ProgressLog:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: float | None = None, completed: float = 0.0,
                 **fields: Any) -> int:
        """Start a task of ``completed`` done already; return its id for :meth:`update`."""
        self.tasks.append(_LoggedTask(description, total, fields, self.clock(), completed,
                                      completed))
        self.update(len(self.tasks) - 1)
        return len(self.tasks) - 1

    def update(self, task_id: int, *, completed: float | None = None,
               total: float | None = None, description: str | None = None,
               **fields: Any) -> None:
        """Set what a task has done; log a line when one is due."""
        task = self.tasks[task_id]
        task.completed = task.completed if completed is None else completed
        task.total = task.total if total is None else total
        task.description = task.description if description is None else description
        task.fields.update(fields)
        if not task.total:
            return
        now = self.clock()
        # The small slack keeps 0.3 of the total from reading as 2.999... tenths.
        step = math.floor(task.completed / task.total / LOG_EVERY_FRACTION + 1e-9)
        if step > task.logged_step or now - task.logged_at >= LOG_EVERY_S:
            task.logged_at, task.logged_step = now, step
            self.write(self._line(task, now))

    @staticmethod
    def _line(task: _LoggedTask, now: float) -> str:
        assert task.total is not None
        elapsed = now - task.started
        parts = [f"{task.description}: {_count_text(task.completed)}/{_count_text(task.total)} "
                 f"({100 * task.completed / task.total:.0f} %)"]
        if "failed" in task.fields:
            parts.append(f"{task.fields['failed']} failed")
        parts.append(f"elapsed {_clock_text(elapsed)}")
        flown = task.completed - task.completed_at_start
        if task.completed >= task.total:
            parts.append("done")
        elif flown > 0 and elapsed > 0:
            parts.append(f"ETA {_clock_text(elapsed / flown * (task.total - task.completed))}")
        else:
            parts.append("ETA unknown yet")
        return "coopnav: " + ", ".join(parts)


def progress_display(trials: bool = False) -> Any:
    """A rich progress bar on stderr with the time elapsed and left when stderr is a
    terminal, a :class:`ProgressLog` otherwise. ``trials``: the tasks count trials and carry
    a ``failed`` field (shown)."""
    from rich.console import Console

    console = Console(stderr=True)
    if not console.is_terminal:
        return ProgressLog()
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn()]
    if trials:
        columns.append(TextColumn("{task.fields[failed]} failed"))
    columns += [TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    return Progress(*columns, console=console, transient=True)


@dataclass
class Interruption:
    """The signal that stopped a command, once one has."""

    signum: int | None = None

    @property
    def name(self) -> str:
        """``SIGINT`` or ``SIGTERM`` (an interrupt raised otherwise counts as SIGINT)."""
        return signal.Signals(self.signum or signal.SIGINT).name

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM."""
        return SIGNAL_EXIT_BASE + (self.signum or signal.SIGINT)


@contextmanager
def interruptible() -> Iterator[Interruption]:
    """While inside, SIGINT and SIGTERM raise :class:`KeyboardInterrupt` in this (the main)
    thread, so a batch stopped by either takes the same path: its finished trials are
    consolidated. The yielded :class:`Interruption` says which signal came. The previous
    handlers are restored on the way out."""
    caught = Interruption()

    def handler(signum: int, frame: FrameType | None) -> None:
        caught.signum = signum
        raise KeyboardInterrupt

    previous = {signum: signal.signal(signum, handler)
                for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield caught
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
