"""Progress of the long commands where no one watches a terminal: log lines on stderr with
the elapsed time and the time left, every tenth of the work or 30 s, whichever first."""

import re
import subprocess
import sys

from coopnav.cli._progress import LOG_EVERY_S, ProgressLog

#: ``coopnav run`` reports every minute of flight (simulation.PROGRESS_EVERY): a 10-minute
#: dead-reckoning flight of two UAVs gives ten reports in a few seconds.
RUN_SETTINGS = ["estimator=dead-reckoning", "scenario.n_uavs=2", "scenario.duration_s=600",
                "output.plots=false", "output.bound=false"]
LINE = re.compile(r"^coopnav: (?P<what>.+): (?P<done>\d+)/(?P<total>\d+) \((?P<pct>\d+) %\)"
                  r"(, \d+ failed)?, elapsed \d+:\d\d:\d\d, (ETA (?P<eta>\d+:\d\d:\d\d)|done|"
                  r"ETA unknown yet)$")


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _log(clock: FakeClock) -> tuple[ProgressLog, list[str]]:
    lines: list[str] = []
    return ProgressLog(write=lines.append, clock=clock), lines


def test_a_line_every_tenth_of_the_total_with_the_time_left():
    clock = FakeClock()
    log, lines = _log(clock)
    task = log.add_task("flying", total=None)
    assert lines == []  # no total yet: nothing to say
    for k in range(1, 101):
        clock.now = float(k)
        log.update(task, completed=k, total=100)
    # The first report, then each tenth passed, the end included.
    assert [int(LINE.match(line)["done"]) for line in lines] == [1, *range(10, 101, 10)]
    # One unit a second: at 40 of 100 after 40 s, 60 s left.
    assert LINE.match(lines[4])["eta"] == "0:01:00"
    assert lines[-1].endswith("elapsed 0:01:40, done")


def test_a_line_every_30_seconds_when_progress_is_slow():
    clock = FakeClock()
    log, lines = _log(clock)
    task = log.add_task("trials", total=1000, failed=0)
    for k in range(1, 20):
        clock.now = k * LOG_EVERY_S / 2
        log.update(task, completed=k, failed=k // 10)
    # The start, then every other update (each 30 s), never a 10 % step.
    assert len(lines) == 1 + 19 // 2
    assert all(LINE.match(line) for line in lines), lines
    assert "1 failed" in lines[-1]


def test_the_trials_done_before_do_not_count_toward_the_rate():
    clock = FakeClock()
    log, lines = _log(clock)
    task = log.add_task("trials", total=100, completed=50, failed=0)
    clock.now = 10.0
    log.update(task, completed=60)
    assert "ETA unknown yet" in lines[0]
    # Ten trials in 10 s: the 40 left take 40 s, not the 6.7 s that counting the 50 gives.
    assert LINE.match(lines[1])["eta"] == "0:00:40"


def test_a_piped_run_reports_its_progress_with_an_eta_on_stderr(tmp_path):
    overrides = [arg for setting in RUN_SETTINGS for arg in ("--set", setting)]
    done = subprocess.run([sys.executable, "-c", "from coopnav.cli import app; app()", "run",
                           "--out", str(tmp_path / "run"), *overrides],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lines = [LINE.match(line) for line in done.stderr.splitlines()]
    assert lines and all(lines), done.stderr
    assert {line["what"] for line in lines} == {"flying (steps)"}
    assert any(line["eta"] for line in lines), done.stderr
    assert lines[-1]["done"] == lines[-1]["total"]
    assert "mean_position_error_m" in done.stdout and "coopnav:" not in done.stdout
