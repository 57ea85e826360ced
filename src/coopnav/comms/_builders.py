"""The named schedules: the paper's three matchings, fast gossip, full exchange, custom."""

from __future__ import annotations

import math
from collections.abc import Sequence

from coopnav.comms._gossip_table import GOSSIP_TABLE, SEARCH_SEED
from coopnav.comms._schedule import Matching, Schedule
from coopnav.errors import CoopnavError

SCHEDULE_NAMES = ("paper", "knodel", "full", "custom")
"""Names accepted by :func:`make_schedule` (and the ``comms.schedule`` config key)."""

def paper_bound(n: int) -> int:
    """The paper's step count ceil(3 N / 8) for one UAV to hold the group's data.

    Yang et al. (2020), sec. III.A, after eq. (2). It is the paper's claim, not a property
    of the schedule: for odd N the propagation model needs more (docs/method.md section 2).
    """
    return math.ceil(3 * n / 8)


def gossip_lower_bound(n: int) -> int:
    """Fewest rounds for all-to-all gossip with one partner per round: ceil(log2 N) for even
    N, ceil(log2 N) + 1 for odd N (Knodel, 1975; Hedetniemi et al., 1988, "A survey of
    gossiping and broadcasting in communication networks", Networks 18:319)."""
    if n == 1:
        return 0
    return math.ceil(math.log2(n)) + n % 2


def paper_matchings(n: int) -> tuple[Matching, ...]:
    """E0, E1, E2 of Yang et al. (2020), sec. III.A, 0-based.

    E0 = {v1v2, v3v4, ...}, E1 = {v2v3, v4v5, ..., vNv1}, E2 = {v1v(N/2+1), ...}. For odd
    N the sets are built for N + 1 and every edge touching the extra UAV is deleted (the
    paper's "E_3" in that paragraph is a typo for E_2).
    """
    m = n + n % 2
    e0 = [(i, i + 1) for i in range(0, m, 2)]
    e1 = [(i, (i + 1) % m) for i in range(1, m, 2)]
    e2 = [(i, i + m // 2) for i in range(m // 2)]
    return tuple(tuple(sorted((min(p), max(p)) for p in edges if max(p) < n))
                 for edges in (e0, e1, e2))


def knodel_matchings(n: int) -> tuple[Matching, ...]:
    """Knodel's minimum-time gossip schedule for even N = 2m, ceil(log2 N) rounds.

    Knodel (1975), "New gossips and telephones", Discrete Math. 13:95. Vertices a_i = 2i and
    b_i = 2i + 1 (so round 0 is the paper's E0); round r pairs a_i with
    b_((i + 2^r - 1) mod m), r = 0 .. ceil(log2 N) - 1.
    """
    if n % 2:
        raise CoopnavError(f"Knodel's construction needs an even N, got {n}")
    m = n // 2
    rounds = math.ceil(math.log2(n))
    return tuple(
        tuple(sorted((2 * i, 2 * ((i + 2**r - 1) % m) + 1) for i in range(m)))
        for r in range(rounds)
    )


def hypercube_matchings(n: int) -> tuple[Matching, ...]:
    """Dimension exchange for N = 2^d: round r pairs i with i XOR 2^r.

    Any d consecutive rounds of the cycle cover all d dimensions, so it gossips in
    log2 N rounds from every starting phase.
    """
    d = n.bit_length() - 1
    if n < 2 or n != 1 << d:
        raise CoopnavError(f"the hypercube schedule needs N a power of two >= 2, got {n}")
    return tuple(tuple((i, i ^ 1 << r) for i in range(n) if i < i ^ 1 << r) for r in range(d))


def paper_schedule(n: int) -> Schedule:
    """The paper's cycle E_(k mod 3) (Yang et al., 2020, sec. III.A)."""
    return Schedule(n, paper_matchings(n), name="paper",
                    construction="Yang et al. (2020) E0, E1, E2")


def full_schedule(n: int) -> Schedule:
    """All-to-all communication at every step, ranging along the paper's matchings."""
    return Schedule(n, paper_matchings(n), name="full", full_exchange=True,
                    construction="all-to-all exchange, paper's ranging pairs")


def knodel_schedule(n: int) -> Schedule:
    """The fastest cyclic gossip schedule coopnav has for N, worst phase measured.

    Per N, the best of the constructions (tests check the choice for N = 2..64):

    - N a power of two: the hypercube, log2 N rounds from every phase, where Knodel's
      schedule cycled needs log2 N + 1 from its worst phase (N >= 8);
    - other N in the precomputed table (every odd N from 3 to 63, and the even N where
      it beats Knodel's): a cyclic schedule found by a seeded search,
      ``python -m coopnav.comms._search`` (a deleted vertex is no sound odd-N schedule:
      it can double the rounds);
    - other even N: Knodel's construction, cycled.

    Raises
    ------
    CoopnavError
        For odd N above the table's range.
    """
    if n == 1:
        return Schedule(1, ((),), name="knodel", construction="single UAV")
    if n & (n - 1) == 0:
        return Schedule(n, hypercube_matchings(n), name="knodel",
                        construction="hypercube (dimension exchange)")
    if n in GOSSIP_TABLE:
        matchings = tuple(_parse_matching(text) for text in GOSSIP_TABLE[n])
        return Schedule(n, matchings, name="knodel",
                        construction=f"searched cycle (seed {SEARCH_SEED})")
    if n % 2 == 0:
        return Schedule(n, knodel_matchings(n), name="knodel",
                        construction="Knodel (1975), cycled")
    largest = max((k for k in GOSSIP_TABLE if k % 2), default=1)
    raise CoopnavError(f"knodel: no schedule for odd N = {n}; the searched table stops at odd "
                       f"N = {largest}; use the paper or full schedule")


def custom_schedule(n: int, matchings: Sequence[Sequence[Sequence[int]]]) -> Schedule:
    """A schedule from a config file: one list of 0-based pairs per step, cycled."""
    return Schedule(n, matchings, name="custom")  # type: ignore[arg-type]


def make_schedule(
    name: str, n: int, matchings: Sequence[Sequence[Sequence[int]]] | None = None
) -> Schedule:
    """The schedule called ``name`` (one of :data:`SCHEDULE_NAMES`) for ``n`` UAVs.

    ``matchings`` is required for ``custom`` and refused otherwise.
    """
    if name not in SCHEDULE_NAMES:
        raise CoopnavError(f"unknown schedule {name!r}; choose one of {', '.join(SCHEDULE_NAMES)}")
    if not isinstance(n, int) or n < 1:
        raise CoopnavError(f"schedule {name}: N must be an integer >= 1, got {n!r}")
    if name == "custom":
        if matchings is None:
            raise CoopnavError("schedule custom: give the matchings, one list of pairs per step")
        return custom_schedule(n, matchings)
    if matchings is not None:
        raise CoopnavError(f"schedule {name}: matchings are only read for the custom schedule")
    return {"paper": paper_schedule, "knodel": knodel_schedule, "full": full_schedule}[name](n)


def _parse_matching(text: str) -> Matching:
    """``"0-3 1-4"`` -> ``((0, 3), (1, 4))``, the table's compact form."""
    pairs = (pair.split("-") for pair in text.split())
    return tuple((int(i), int(j)) for i, j in pairs)
