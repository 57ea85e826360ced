"""A cyclic schedule of matchings: who talks to, and ranges with, whom at each 5 Hz step."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from coopnav.errors import CoopnavError

Pair = tuple[int, int]
Matching = tuple[Pair, ...]

IDLE = -1
"""Partner index of a UAV that has no partner at a step (odd N, or a custom schedule)."""


@dataclass(frozen=True)
class Schedule:
    """An immutable cycle of matchings over the UAVs ``0 .. n-1``.

    At communication step ``k`` UAV pairs ``matching(k) = matchings[k % period]`` exchange
    their packet stores and range with each other (Yang et al., 2020, sec. III.A: the
    ranging partner is the communication partner). Each matching pairs a UAV at most once.

    Parameters
    ----------
    n
        Number of UAVs, >= 1.
    matchings
        One matching per step of the cycle, each a sequence of 0-based pairs ``(i, j)``;
        pairs are stored sorted (``i < j``, pairs in increasing order).
    name
        The schedule's name in configs and tables (``paper``, ``knodel``, ``full``, ...).
    construction
        How the matchings were built, for reports (e.g. ``"Knodel (1975), cycled"``).
    full_exchange
        Communication is all-to-all at every step (every UAV receives every UAV's data at
        once) while ranging stays pairwise along ``matchings``: the authors' simulation
        default, kept as a reference case.

    Raises
    ------
    CoopnavError
        A step that is not a matching (a UAV twice, a self-pair, an index out of range),
        an empty cycle, or a UAV never reached over a cycle, naming the step and UAV.
    """

    n: int
    matchings: tuple[Matching, ...]
    name: str = "custom"
    construction: str = "given matchings"
    full_exchange: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.n, int | np.integer) or self.n < 1:
            raise CoopnavError(f"schedule {self.name}: N must be an integer >= 1, got {self.n!r}")
        object.__setattr__(self, "n", int(self.n))
        where = f"schedule {self.name}: "
        matchings = tuple(_normalise_matching(f"{where}step {step}", m, self.n) for step, m in
                          enumerate(_as_sequence(self.matchings, f"{where}the matchings")))
        if not matchings:
            raise CoopnavError(f"{where}a schedule needs at least one step")
        object.__setattr__(self, "matchings", matchings)
        for step, matching in enumerate(matchings):
            paired: set[int] = set()
            for uav in (uav for pair in matching for uav in pair):
                if uav in paired:
                    raise CoopnavError(f"{where}step {step}: UAV {uav} appears in two pairs")
                paired.add(uav)
        unreached = _first_unreached(self.n, self.measured_pairs)
        if unreached is not None:
            raise CoopnavError(
                f"{where}UAV {unreached} is never reached from UAV 0 over a "
                f"cycle of {self.period} steps; the pairs must connect all {self.n} UAVs")

    @property
    def period(self) -> int:
        """Number of steps in one cycle."""
        return len(self.matchings)

    def matching(self, step: int) -> Matching:
        """The pairs that communicate and range at step ``step`` (any integer >= 0)."""
        return self.matchings[step % self.period]

    @cached_property
    def pair_index(self) -> tuple[tuple[NDArray[np.intp], NDArray[np.intp]], ...]:
        """Per phase, the two index arrays ``(first, second)`` of its pairs, for vector code."""
        out = []
        for matching in self.matchings:
            pairs = np.array(matching, dtype=np.intp).reshape(-1, 2)
            first, second = pairs[:, 0].copy(), pairs[:, 1].copy()
            first.setflags(write=False)
            second.setflags(write=False)
            out.append((first, second))
        return tuple(out)

    @cached_property
    def measured_pairs(self) -> frozenset[Pair]:
        """The pairs ranged at least once over a cycle (ranging follows the matchings)."""
        return frozenset(pair for matching in self.matchings for pair in matching)

    @property
    def pair_count(self) -> int:
        """All unordered pairs of UAVs, N (N - 1) / 2."""
        return self.n * (self.n - 1) // 2


def _as_sequence(value: object, what: str) -> Sequence[object]:
    if isinstance(value, str | bytes) or not isinstance(value, Iterable):
        raise CoopnavError(f"{what} must be a list, got {value!r}")
    return tuple(value)


def _normalise_matching(where: str, matching: object, n: int) -> Matching:
    pairs = []
    for pair in _as_sequence(matching, where):
        items = _as_sequence(pair, f"{where}: pair")
        if len(items) != 2 or not all(isinstance(v, int | np.integer) and not isinstance(v, bool)
                                      for v in items):
            raise CoopnavError(f"{where}: {pair!r} is not a pair of UAV indices")
        i, j = int(items[0]), int(items[1])  # type: ignore[call-overload]
        for uav in (i, j):
            if not 0 <= uav < n:
                raise CoopnavError(
                    f"{where}: UAV {uav} is out of range for N = {n} (UAVs 0..{n - 1})")
        if i == j:
            raise CoopnavError(f"{where}: pair ({i}, {j}) pairs UAV {i} with itself")
        pairs.append((min(i, j), max(i, j)))
    return tuple(sorted(pairs))


def _first_unreached(n: int, pairs: Iterable[Pair]) -> int | None:
    """The lowest UAV outside UAV 0's component of the union graph, or None if connected."""
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for i, j in pairs:
        neighbours[i].append(j)
        neighbours[j].append(i)
    seen = {0}
    frontier = [0]
    while frontier:
        uav = frontier.pop()
        for other in neighbours[uav]:
            if other not in seen:
                seen.add(other)
                frontier.append(other)
    missing = sorted(set(range(n)) - seen)
    return missing[0] if missing else None
