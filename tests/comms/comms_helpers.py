"""Shared strategies and brute-force references for the communication tests."""

from __future__ import annotations

import hypothesis.strategies as st
from hypothesis import assume

from coopnav.comms import PacketStore, Schedule
from coopnav.errors import CoopnavError


def is_complete(store: PacketStore, step: int) -> bool:
    """Whether ``store``'s packet of step ``step`` holds the entries of every UAV its UAV
    counts in the group."""
    return bool(store.holds(step)[store.network.members(store.uav)].all())


def brute_rounds(schedule: Schedule, phase: int) -> int:
    """Rounds until every UAV knows every UAV's data, with Python sets (independent code)."""
    n = schedule.n
    know = [{i} for i in range(n)]
    rounds = 0
    while any(len(k) < n for k in know):
        if schedule.full_exchange:
            know = [set(range(n)) for _ in range(n)]
        else:
            for i, j in schedule.matchings[(phase + rounds) % schedule.period]:
                union = know[i] | know[j]
                know[i], know[j] = set(union), set(union)
        rounds += 1
    return rounds


@st.composite
def schedules(draw: st.DrawFn, max_n: int = 9, max_period: int = 4) -> Schedule:
    """Random valid schedules: each step a random (near-)matching; rejects disconnected ones."""
    n = draw(st.integers(2, max_n))
    period = draw(st.integers(1, max_period))
    matchings = []
    for _ in range(period):
        order = draw(st.permutations(range(n)))
        pairs = [(order[a], order[a + 1]) for a in range(0, n - 1, 2)]
        keep = draw(st.lists(st.booleans(), min_size=len(pairs), max_size=len(pairs)))
        matchings.append([p for p, k in zip(pairs, keep, strict=True) if k or len(pairs) == 1])
    full = draw(st.booleans()) if draw(st.integers(0, 4)) == 0 else False
    try:
        return Schedule(n, matchings, name="random", full_exchange=full)
    except CoopnavError:
        assume(False)
        raise


class ReferenceStores:
    """What each UAV's store can have reached, stepped with Python sets (independent code).

    ``reached[i]`` holds every ``(k, j)`` whose entry d_k^(j) reached UAV i along
    time-respecting paths (one hop per step, both ways over an up link) if no store ever
    forgot anything; ``ready[i]`` the newest step through which every packet is complete in
    it; ``lags[k][j]`` the lag entry d_k^(j) carries (``k - ready[j]`` before step k, capped).
    """

    def __init__(self, n: int, max_lag: int = 255) -> None:
        self.n = n
        self.max_lag = max_lag
        self.reached: list[set[tuple[int, int]]] = [set() for _ in range(n)]
        self.ready = [-1] * n
        self.newest_complete = [-1] * n
        self.lags: list[list[int]] = []
        self.steps = 0

    def step(self, links: set[tuple[int, int]]) -> None:
        k = self.steps
        self.lags.append([min(k - self.ready[j], self.max_lag) for j in range(self.n)])
        for i in range(self.n):
            self.reached[i].add((k, i))
        before = [set(r) for r in self.reached]
        for a, b in links:
            self.reached[a] |= before[b]
            self.reached[b] |= before[a]
        for i in range(self.n):
            complete = [s for s in range(k + 1) if self.holds(i, s) == set(range(self.n))]
            self.newest_complete[i] = max(complete, default=-1)
            while self.ready[i] < k and self.ready[i] + 1 in complete:
                self.ready[i] += 1
        self.steps += 1

    def holds(self, uav: int, step: int) -> set[int]:
        """The UAVs whose entry of ``step`` has reached ``uav``."""
        return {j for s, j in self.reached[uav] if s == step}
