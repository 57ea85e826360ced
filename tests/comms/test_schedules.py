"""Schedule validation and the constructions (paper, Knodel, hypercube, custom)."""

from __future__ import annotations

import itertools
import math

import hypothesis.strategies as st
import pytest
from comms_helpers import schedules
from hypothesis import given

from coopnav.comms import (
    SCHEDULE_NAMES,
    Schedule,
    custom_schedule,
    full_schedule,
    hypercube_matchings,
    knodel_matchings,
    knodel_schedule,
    make_schedule,
    paper_matchings,
    paper_schedule,
    rounds_by_phase,
    rounds_to_complete,
)
from coopnav.errors import CoopnavError


@pytest.mark.parametrize(("n", "matchings", "message"), [
    (4, [[(0, 1), (1, 2)]], "step 0: UAV 1 appears in two pairs"),
    (6, [[(0, 1), (2, 3), (4, 5)], [(2, 3), (5, 2)]], "step 1: UAV 2 appears in two pairs"),
    (6, [[(0, 1)], [(1, 2)], [(3, 3)]], "step 2: pair (3, 3) pairs UAV 3 with itself"),
    (8, [[(0, 1)], [(1, 9)]], "step 1: UAV 9 is out of range for N = 8"),
    (8, [[(-1, 2)]], "step 0: UAV -1 is out of range"),
    (4, [[(0, 1)], [(1, 2)]], "UAV 3 is never reached from UAV 0"),
    (5, [[(1, 2), (3, 4)], [(2, 3)]], "UAV 1 is never reached from UAV 0"),
    (3, [[(0, 1, 2)]], "step 0: (0, 1, 2) is not a pair of UAV indices"),
    (3, [[(0, 1.5)]], "step 0: (0, 1.5) is not a pair"),
    (3, [], "at least one step"),
    (0, [[]], "N must be an integer >= 1"),
])
def test_bad_schedules_are_refused_naming_step_and_uav(n, matchings, message):
    with pytest.raises(CoopnavError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Schedule(n, matchings)


@given(n=st.integers(3, 12), data=st.data())
def test_a_uav_twice_in_a_step_is_named_with_the_first_bad_step(n, data):
    period = data.draw(st.integers(1, 4))
    matchings = [[(i, i + 1) for i in range(0, n - 1, 2)] for _ in range(period)]
    bad_step = data.draw(st.integers(0, period - 1))
    i, j, k = data.draw(st.permutations(range(n)))[:3]
    matchings[bad_step] = [(i, j), (i, k)]
    with pytest.raises(CoopnavError, match=f"step {bad_step}: UAV {i} appears in two pairs"):
        Schedule(n, matchings)


@given(schedules())
def test_the_cycle_repeats_the_matchings_with_sorted_pairs(schedule):
    for step in range(3 * schedule.period):
        matching = schedule.matching(step)
        assert matching == schedule.matchings[step % schedule.period]
        assert all(i < j for i, j in matching) and list(matching) == sorted(matching)


def test_pairs_are_normalised_and_the_schedule_is_immutable():
    schedule = custom_schedule(4, [[[3, 2], [1, 0]], [[2, 1]], [[0, 3]]])
    assert schedule.matchings == (((0, 1), (2, 3)), ((1, 2),), ((0, 3),))
    assert schedule.measured_pairs == {(0, 1), (2, 3), (1, 2), (0, 3)}
    with pytest.raises(AttributeError):
        schedule.n = 5  # type: ignore[misc]


def test_paper_edge_sets_for_four_uavs_are_all_perfect_matchings():
    """Paper sec. III.A: for N = 4 the edge sets E0, E1, E2 are all the perfect matchings."""
    all_matchings = {frozenset([(0, a), tuple(sorted(set(range(1, 4)) - {a}))])
                     for a in range(1, 4)}
    assert {frozenset(m) for m in paper_matchings(4)} == all_matchings


@pytest.mark.parametrize("n", range(2, 65, 2))
def test_paper_edge_sets_for_even_n_follow_the_definitions(n):
    """docs/method.md section 2, 1-based: E0 = {v1v2, v3v4, ...}, E1 = {v2v3, ..., vNv1},
    E2 = {v1v(N/2+1), ...}."""
    half = n // 2
    spec = [
        {frozenset((2 * a - 1, 2 * a)) for a in range(1, half + 1)},
        {frozenset((2 * a, 2 * a + 1)) for a in range(1, half)} | {frozenset((n, 1))},
        {frozenset((a, a + half)) for a in range(1, half + 1)},
    ]
    ours = [{frozenset((i + 1, j + 1)) for i, j in m} for m in paper_matchings(n)]
    assert ours == spec


@pytest.mark.parametrize("n", range(1, 64, 2))
def test_odd_paper_sets_delete_the_extra_uav(n):
    for odd, even in zip(paper_matchings(n), paper_matchings(n + 1), strict=True):
        assert set(odd) == {p for p in even if n not in p}


@pytest.mark.parametrize("n", range(2, 65, 2))
def test_knodel_construction_gossips_in_ceil_log2_rounds_from_phase_zero(n):
    """Knodel (1975): the construction is a minimum-time gossip scheme for even N."""
    schedule = Schedule(n, knodel_matchings(n))
    assert schedule.period == math.ceil(math.log2(n))
    assert rounds_to_complete(schedule, 0) == math.ceil(math.log2(n))


@pytest.mark.parametrize("d", range(1, 7))
def test_hypercube_gossips_in_log2_rounds_from_every_phase(d):
    schedule = Schedule(2**d, hypercube_matchings(2**d))
    assert rounds_by_phase(schedule) == (d,) * d


def test_constructions_refuse_sizes_they_cannot_build():
    with pytest.raises(CoopnavError, match="even N"):
        knodel_matchings(7)
    with pytest.raises(CoopnavError, match="power of two"):
        hypercube_matchings(12)
    with pytest.raises(CoopnavError, match="odd N = 65"):
        knodel_schedule(65)


def test_make_schedule_names_and_errors():
    assert [make_schedule(name, 6).name for name in ("paper", "knodel", "full")] == [
        "paper", "knodel", "full"]
    assert make_schedule("paper", 6) == paper_schedule(6)
    assert make_schedule("custom", 3, [[(0, 1)], [(1, 2)]]).period == 2
    assert full_schedule(6).full_exchange and not paper_schedule(6).full_exchange
    assert full_schedule(6).matchings == paper_schedule(6).matchings
    with pytest.raises(CoopnavError, match="unknown schedule 'ring'"):
        make_schedule("ring", 4)
    with pytest.raises(CoopnavError, match="give the matchings"):
        make_schedule("custom", 4)
    with pytest.raises(CoopnavError, match="only read for the custom"):
        make_schedule("paper", 4, [[(0, 1)]])
    with pytest.raises(CoopnavError, match="N must be"):
        make_schedule("paper", 0)
    assert "custom" in SCHEDULE_NAMES


def test_a_lone_uav_needs_no_exchange():
    for name in ("paper", "knodel", "full"):
        schedule = make_schedule(name, 1)
        assert rounds_by_phase(schedule) == (0,) * schedule.period
        assert not schedule.measured_pairs


@pytest.mark.parametrize("n", [2, 3, 4, 7, 8, 16, 33])
def test_measured_pairs_are_those_ranged_over_a_cycle(n):
    for name in ("paper", "knodel", "full"):
        schedule = make_schedule(name, n)
        ranged = {tuple(sorted(p)) for step in range(schedule.period)
                  for p in schedule.matching(step)}
        assert schedule.measured_pairs == ranged
        assert schedule.pair_count == len(list(itertools.combinations(range(n), 2)))
