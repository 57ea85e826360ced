"""How a trial spreads its particle filters over the cores, so that its speed holds when
other programs share them.

A filter step is a few kernel calls of a fraction of a millisecond each. Split across
numba's threads (OpenMP), every call ends at a barrier that waits for its slowest thread, and
a thread that another program has taken the core from holds the barrier for the whole of
that program's time slice (milliseconds): beside one busy process, a trial of such calls ran
three times slower than alone. The layouts here keep the cores busy without such barriers:

- :class:`FilterPool`, when a UAV group runs several filters (``filter.mode =
  per-vehicle``): the filters of a radio step are tasks that a few threads take one at a
  time, each filter on one numba thread. A thread that loses its core holds back only the
  filter it took; the others take the rest. The pool has one thread more than numba's
  count, so a thread waiting for its core leaves the others enough to keep every free core
  busy.
- :class:`ThreadGovernor`, when one filter runs (``filter.mode = tracked``): its kernels
  keep numba's threads while those pay, and run on one thread while they do not. The
  governor times the filter's steps and, now and then, a few steps on the other thread
  count; it takes the faster.

Every kernel computes each particle alone (the noise is a counter-based stream, the sums take
one fixed order), and every filter has its own generator, so the numbers are the same bit
for bit in every layout and for every thread count; only the time differs.

``COOPNAV_PARALLEL`` chooses the layout: ``adaptive`` (the default, as above), ``kernel``
(every kernel on all of numba's threads, no pool and no governor) or ``single`` (one thread).
"""

from __future__ import annotations

import itertools
import math
import os
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import numba

from coopnav.errors import CoopnavError

#: The environment variable that chooses the layout, and its values (the first is the default).
LAYOUT_VARIABLE = "COOPNAV_PARALLEL"
LAYOUTS = ("adaptive", "kernel", "single")
#: numba's threading layer that cannot take kernel calls from two threads at once.
UNSAFE_LAYER = "workqueue"
#: A probe runs at least this many steps on another thread count, and for at least this long
#: (s): a scheduler's time slices are milliseconds, and a probe shorter than several could
#: fall in a lucky one.
PROBE_STEPS = 16
PROBE_MIN_S = 0.03
#: A probe ends early, not taken, once the mean of at least :data:`EARLY_STEPS` of its
#: steps is this much over the current count's (threads beside another program can take
#: several times one thread's time a step).
EARLY_STEPS = 4
ABANDON_RATIO = 1.25
#: Filter time (s) before the first probe, and the longest gap between probes: the gap
#: doubles at every probe, so that the probes' cost (the steps on the worse count) falls
#: below 1 % of the flight. Another program that starts is caught sooner, by the trigger;
#: one that ends, within a gap.
FIRST_PROBE_GAP_S = 0.05
LONGEST_PROBE_GAP_S = 10.0
#: Another count is taken when its steps' mean time is below this share of the current
#: one's over as many steps (a small edge is not worth a switch on a noisy machine). Means,
#: not medians: beside another program, a few steps on threads take many times the others,
#: and they are the cost.
SWITCH_SHARE = 0.85
#: On several threads, a probe comes at once when the mean time of the last
#: :data:`PROBE_STEPS` steps grows this much over what it was at the last decision (another
#: program has started, say).
SLOWDOWN_TRIGGER = 1.5
#: The current count's step times kept for the comparison.
RECENT_STEPS = 4096

T = TypeVar("T")


def layout() -> str:
    """The layout ``COOPNAV_PARALLEL`` asks for (``adaptive`` when unset).

    Raises
    ------
    CoopnavError
        A value not in :data:`LAYOUTS`.
    """
    value = os.environ.get(LAYOUT_VARIABLE, LAYOUTS[0]).strip().lower() or LAYOUTS[0]
    if value not in LAYOUTS:
        raise CoopnavError(f"environment variable {LAYOUT_VARIABLE}={value!r} is not a "
                           f"layout; set it to one of {', '.join(LAYOUTS)} or unset it")
    return value


@contextmanager
def chosen_layout(name: str) -> Iterator[None]:
    """:func:`layout` set to ``name`` meanwhile, for the estimators made in the block."""
    if name not in LAYOUTS:
        raise ValueError(f"{name!r} is not a layout; choose one of {', '.join(LAYOUTS)}")
    before = os.environ.get(LAYOUT_VARIABLE)
    os.environ[LAYOUT_VARIABLE] = name
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(LAYOUT_VARIABLE, None)
        else:
            os.environ[LAYOUT_VARIABLE] = before


@contextmanager
def numba_threads(count: int) -> Iterator[None]:
    """numba's thread count for this thread set to ``count`` meanwhile (numba keeps one per
    thread)."""
    before = numba.get_num_threads()
    numba.set_num_threads(count)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def _started_layer() -> str | None:
    """numba's threading layer, or None before any parallel kernel has run."""
    try:
        return str(numba.threading_layer())
    except ValueError:
        return None


class FilterPool:
    """Threads that step several filters at once, one numba thread each.

    Parameters
    ----------
    width
        Threads that take tasks, the calling thread included (1: the caller does all).
    kernel_threads
        numba threads of each task's kernels (1 where the pool has several threads).
    """

    def __init__(self, width: int, kernel_threads: int = 1) -> None:
        if width < 1 or kernel_threads < 1:
            raise ValueError(f"a pool needs at least one thread and its kernels one, got "
                             f"{width} and {kernel_threads}")
        if width > 1 and kernel_threads > 1:
            raise ValueError("a pool of several threads runs each task's kernels on one")
        self.width = width
        self.kernel_threads = kernel_threads
        self._executor: ThreadPoolExecutor | None = None

    def map(self, work: Callable[[T], object], items: Sequence[T]) -> None:
        """Call ``work(item)`` once for every item, spread over the pool's threads; return
        when all are done, raising the first error any call raised.

        Each thread takes the next item not yet taken (so one slowed by another program
        takes fewer); the caller takes items too. ``work`` must touch nothing that the
        calls for other items touch.
        """
        helpers = min(self.width, len(items)) - 1
        layer = _started_layer()
        if helpers < 1 or layer is None or layer == UNSAFE_LAYER:
            # Before the first kernel has started numba's threads, which layer they are is
            # not known: these calls run here, and start them.
            with numba_threads(self.kernel_threads):
                for item in items:
                    work(item)
            return
        take = itertools.count().__next__

        def take_and_work() -> None:
            while (index := take()) < len(items):
                work(items[index])

        futures = [self._pool().submit(take_and_work) for _ in range(helpers)]
        try:
            with numba_threads(1):
                take_and_work()
        finally:
            # Every helper finished before the items' results are read, or an error leaves.
            errors = [future.exception() for future in futures]
        first = next((error for error in errors if error is not None), None)
        if first is not None:
            raise first

    def _pool(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(self.width - 1, "coopnav-filter",
                                                initializer=numba.set_num_threads,
                                                initargs=(1,))
        return self._executor


_POOLS: dict[tuple[int, int], FilterPool] = {}
_POOLS_LOCK = threading.Lock()


def _shared_pool(width: int, kernel_threads: int) -> FilterPool:
    """The process's one pool of ``width`` threads with ``kernel_threads`` each."""
    with _POOLS_LOCK:
        return _POOLS.setdefault((width, kernel_threads), FilterPool(width, kernel_threads))


def filter_pool(filters: int) -> FilterPool:
    """The process's pool for ``filters`` filters at a time under :func:`layout`.

    ``adaptive``: numba's thread count plus one threads (at most one a filter), each
    filter's kernels on one thread; one thread when numba runs on one (a Monte Carlo
    worker). ``kernel``: the caller alone, every kernel on numba's threads. ``single``: the
    caller alone on one thread.
    """
    threads = numba.get_num_threads()
    chosen = layout()
    width = min(threads + 1, filters) if threads > 1 and chosen == "adaptive" else 1
    return _shared_pool(width, threads if chosen == "kernel" else 1)


def _forget_pools() -> None:
    # A forked child has none of its parent's threads: its pools must start their own.
    _POOLS.clear()


os.register_at_fork(after_in_child=_forget_pools)


def filter_governor() -> ThreadGovernor:
    """A governor of one filter's thread count under :func:`layout`: choosing between
    numba's threads and one (``adaptive``), or kept on numba's threads (``kernel``) or on one
    (``single``)."""
    chosen = layout()
    threads = numba.get_num_threads()
    if chosen == "single" or threads == 1:
        return ThreadGovernor((1,))
    return ThreadGovernor((threads, 1) if chosen == "adaptive" else (threads,))


class ThreadGovernor:
    """numba's thread count for one filter's steps, chosen by their measured times.

    The steps run on the current count and are timed. Every so often the next steps (at
    least :data:`PROBE_STEPS` and :data:`PROBE_MIN_S`, fewer when they are clearly slower)
    run on another count, each in turn, and the governor takes it when their mean time is
    below :data:`SWITCH_SHARE` of the current count's over as many steps just before.

    Parameters
    ----------
    choices
        The thread counts, the first taken at the start (the idle machine's best).
    """

    def __init__(self, choices: Sequence[int]) -> None:
        if not choices or min(choices) < 1:
            raise ValueError(f"a governor needs thread counts of at least 1, got {choices}")
        self.choices = tuple(choices)
        self.current = 0
        self.switches = 0
        self._recent: deque[float] = deque(maxlen=RECENT_STEPS)
        self._probe: list[float] = []
        self._next_probe = 1 % len(self.choices)
        self._gap_s = FIRST_PROBE_GAP_S
        self._since_probe_s = 0.0
        self._decided_mean = math.inf

    @property
    def threads(self) -> int:
        """The thread count the next steps run on (the probed one during a probe)."""
        return self.choices[self._next_probe if self._probing() else self.current]

    @contextmanager
    def steps(self, count: int) -> Iterator[None]:
        """Run ``count`` filter steps on :attr:`threads` numba threads, timed."""
        with numba_threads(self.threads):
            started = time.perf_counter()
            yield
            elapsed = time.perf_counter() - started
        if len(self.choices) > 1 and count > 0:
            self._record(elapsed, count)

    def _probing(self) -> bool:
        return len(self.choices) > 1 and (bool(self._probe)
                                          or self._since_probe_s >= self._gap_s)

    def _record(self, elapsed_s: float, count: int) -> None:
        per_step = [elapsed_s / count] * count
        if self._probing():
            self._probe += per_step
            if ((len(self._probe) >= PROBE_STEPS and sum(self._probe) >= PROBE_MIN_S)
                    or (len(self._probe) >= EARLY_STEPS and statistics.fmean(self._probe)
                        > ABANDON_RATIO * self._current_mean(len(self._probe)))):
                self._decide()
            return
        self._recent.extend(per_step)
        self._since_probe_s += elapsed_s
        last = list(itertools.islice(reversed(self._recent), PROBE_STEPS))
        if (self.choices[self.current] > 1 and len(last) == PROBE_STEPS
                and statistics.fmean(last) > SLOWDOWN_TRIGGER * self._decided_mean):
            # A probe after these steps, compared with the steps since the slowdown alone.
            self._recent.clear()
            self._recent.extend(reversed(last))
            self._since_probe_s = self._gap_s

    def _current_mean(self, steps: int) -> float:
        """Mean time of the current count's last ``steps`` steps, and at least
        :data:`PROBE_STEPS` (inf: none yet)."""
        before = list(itertools.islice(reversed(self._recent), max(steps, PROBE_STEPS)))
        return statistics.fmean(before) if before else math.inf

    def _decide(self) -> None:
        probe = statistics.fmean(self._probe)
        current = self._current_mean(len(self._probe))
        probed = self._next_probe
        self._probe = []
        self._since_probe_s = 0.0
        self._gap_s = min(2 * self._gap_s, LONGEST_PROBE_GAP_S)
        if probe < SWITCH_SHARE * current:
            self.current = probed
            self.switches += 1
            self._recent.clear()
            self._decided_mean = probe
        else:
            self._decided_mean = current
        # The next probe: the count after this one, in turn, that is not the current.
        self._next_probe = next(index % len(self.choices)
                                for index in range(probed + 1, probed + len(self.choices) + 1)
                                if index % len(self.choices) != self.current)
