"""What two processes give on this machine: the reference for the Monte Carlo speed-up.

A virtual machine's two cores need not give twice the work of one (hyperthreads of one core
on the host, neighbours on the host). The same pure-Python loop timed in one process and in
two at once says how much the machine gives, measured in the same run as the batches.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

#: Iterations of the loop: about a second of one core.
LOOP_ITERATIONS = 10_000_000


def busy_loop(iterations: int) -> float:
    """Wall time (s) of ``iterations`` rounds of integer arithmetic in the interpreter."""
    start = time.perf_counter()
    total = 0
    for i in range(iterations):
        total += i * i
    return time.perf_counter() - start


def two_process_scaling(iterations: int = LOOP_ITERATIONS, repeats: int = 2) -> float:
    """Work done per second by two processes at once over that of one: 2 for two whole cores.

    Each of ``repeats`` rounds times the loop here, then in two fresh processes at once (their
    own times, so starting them does not count); the best of each counts.
    """
    context = multiprocessing.get_context("spawn")
    one, two = [], []
    with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
        # Both processes started and warm before any round.
        list(pool.map(busy_loop, [1000, 1000]))
        for _ in range(repeats):
            one.append(busy_loop(iterations))
            two.append(max(pool.map(busy_loop, [iterations, iterations])))
    return 2.0 * min(one) / min(two)
