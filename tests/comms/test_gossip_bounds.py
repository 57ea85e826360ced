"""Rounds from the propagation model: the paper cycle's facts (docs/method.md section 2), the
fast schedule's bounds, N = 2..64."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from comms_helpers import brute_rounds, schedules
from hypothesis import given

from coopnav.comms import (
    Schedule,
    full_schedule,
    gossip_lower_bound,
    knodel_matchings,
    knodel_schedule,
    paper_bound,
    paper_schedule,
    rounds_by_phase,
    rounds_by_uav,
    worst_rounds,
)
from coopnav.comms._gossip_table import GOSSIP_TABLE, SEARCH_ITERATIONS, SEARCH_SEED

SIZES = range(2, 65)

# docs/method.md section 2: worst starting phase of the paper's cycle, and the paper's ceil(3N/8).
PAPER_ROUNDS = {4: 2, 8: 3, 12: 5, 16: 6, 20: 8, 32: 12, 3: 3, 7: 4, 9: 6, 15: 8}
PAPER_BOUND = {4: 2, 8: 3, 12: 5, 16: 6, 20: 8, 32: 12, 3: 2, 7: 3, 9: 4, 15: 6}


@pytest.mark.parametrize("n", sorted(PAPER_ROUNDS))
def test_paper_cycle_reproduces_spec_facts(n):
    assert worst_rounds(paper_schedule(n)) == PAPER_ROUNDS[n]
    assert paper_bound(n) == PAPER_BOUND[n]


@given(schedules())
def test_rounds_by_phase_match_a_set_based_brute_force(schedule):
    assert rounds_by_phase(schedule) == tuple(
        brute_rounds(schedule, phase) for phase in range(schedule.period))
    for phase in range(schedule.period):
        assert rounds_by_uav(schedule, phase).max() == brute_rounds(schedule, phase)


@pytest.mark.parametrize("n", SIZES)
def test_named_schedules_match_the_brute_force(n):
    for schedule in (paper_schedule(n), knodel_schedule(n)):
        assert rounds_by_phase(schedule) == tuple(
            brute_rounds(schedule, phase) for phase in range(schedule.period))


@pytest.mark.parametrize("n", SIZES)
def test_fast_schedule_meets_the_issue_bounds(n):
    worst = worst_rounds(knodel_schedule(n))
    allowed = math.ceil(math.log2(n)) + (1 if n % 2 == 0 else 3)
    assert gossip_lower_bound(n) <= worst <= allowed
    if n >= 13:
        assert worst < worst_rounds(paper_schedule(n))


@pytest.mark.parametrize("n", SIZES)
def test_fast_schedule_is_the_best_construction_available(n):
    worst = worst_rounds(knodel_schedule(n))
    if n % 2 == 0:
        assert worst <= worst_rounds(Schedule(n, knodel_matchings(n)))
    if n & (n - 1) == 0:
        assert worst == math.log2(n) == gossip_lower_bound(n)
    assert worst <= worst_rounds(paper_schedule(n)) or n < 13


@pytest.mark.parametrize("n", [2, 3, 8, 15])
def test_full_exchange_completes_in_one_round(n):
    assert rounds_by_phase(full_schedule(n)) == (1, 1, 1)


def test_table_holds_every_odd_size_and_only_valid_schedules():
    assert {n for n in GOSSIP_TABLE if n % 2} == set(range(3, 64, 2))
    for n in GOSSIP_TABLE:
        assert knodel_schedule(n).construction.startswith("searched")


@pytest.mark.parametrize("n", [3, 5, 6, 7, 9, 10, 11, 12])
def test_search_regenerates_the_table_deterministically(n):
    from coopnav.comms._search import table_entry

    found = table_entry(n, SEARCH_SEED, SEARCH_ITERATIONS)
    if n in GOSSIP_TABLE:
        assert found == knodel_schedule(n).matchings
    else:
        assert found is None
        assert knodel_schedule(n).construction == "Knodel (1975), cycled"


@pytest.mark.slow
def test_the_whole_table_regenerates_byte_for_byte(tmp_path):
    """``python -m coopnav.comms._search`` rewrites the committed table exactly (~5 min)."""
    from coopnav.comms import _gossip_table, _search

    out = tmp_path / "table.py"
    _search.main(["--seed", str(SEARCH_SEED), "--iterations", str(SEARCH_ITERATIONS),
                  "--out", str(out)])
    assert out.read_text() == Path(_gossip_table.__file__).read_text()
