"""Packet stores against brute-force propagation, with payloads really encoded and decoded."""

from __future__ import annotations

import hypothesis.strategies as st
import numpy as np
import pytest
from comms_helpers import reference_holdings, schedules
from hypothesis import given, settings

from coopnav.comms import (
    CommsNetwork,
    decode_message,
    knodel_schedule,
    make_entries,
    make_schedule,
    paper_schedule,
)
from coopnav.errors import CoopnavError


def random_entries(rng: np.random.Generator, partner: np.ndarray) -> np.ndarray:
    n = len(partner)
    return make_entries(rng.normal(50, 10, n), rng.normal(0, 0.01, n),
                        rng.uniform(900, 1100, n), rng.normal(0, 200, n), partner)


def run_pair(schedule, loss, seed, steps):
    """A fast and a payload network, same seed; returns both, the link history, the entries."""
    fast = CommsNetwork(schedule, loss=loss, rng=np.random.default_rng(seed))
    real = CommsNetwork(schedule, loss=loss, rng=np.random.default_rng(seed), payloads=True)
    values = np.random.default_rng(seed + 1)
    history, sent = [], []
    for _ in range(steps):
        links = fast.links()
        np.testing.assert_array_equal(real.links(), links)
        history.append({(int(a), int(b)) for a, b in links})
        entries = random_entries(values, fast.partners())
        sent.append(entries)
        fast.step(entries)
        real.step(entries)
        np.testing.assert_array_equal(real.last_exchange_bytes, fast.last_exchange_bytes)
    return fast, real, history, sent


@settings(max_examples=60, deadline=None)
@given(schedule=schedules(), loss=st.sampled_from([0.0, 0.2, 0.5, 0.8]),
       seed=st.integers(0, 2**16), steps=st.integers(1, 40))
def test_stores_hold_exactly_what_reached_them(schedule, loss, seed, steps):
    fast, real, history, sent = run_pair(schedule, loss, seed, steps)
    newest, holdings = reference_holdings(schedule.n, history)
    for network in (fast, real):
        np.testing.assert_array_equal(network.newest_complete, newest)
        for i in range(schedule.n):
            store = network.store(i)
            for k in range(steps):
                expected = holdings[i].get(k, set())
                assert set(np.flatnonzero(store.holds(k))) == expected, (i, k)
                assert store.is_complete(k) == (len(expected) == schedule.n)
            assert store.steps() == sorted(k for k, js in holdings[i].items() if js)
    for i in range(schedule.n):
        for k in range(steps):
            decoded = real.store(i).entries(k)
            held = sorted(holdings[i].get(k, set()))
            assert decoded["uav"].tolist() == held
            assert decoded.tobytes() == sent[k][held].tobytes()
            assert fast.store(i).entries(k).tobytes() == decoded.tobytes()


@settings(max_examples=30, deadline=None)
@given(schedule=schedules(), seed=st.integers(0, 2**16), steps=st.integers(1, 30))
def test_a_uav_learns_nothing_from_a_step_without_an_up_link(schedule, seed, steps):
    real = CommsNetwork(schedule, loss=0.5, rng=np.random.default_rng(seed), payloads=True)
    for _ in range(steps):
        linked = set(real.links().ravel().tolist())
        before = [[real.store(i).holds(k).copy() for k in range(real.step_index)]
                  for i in range(schedule.n)]
        real.step()
        for i in set(range(schedule.n)) - linked:
            for k, had in enumerate(before[i]):
                assert not (real.store(i).holds(k) & ~had).any()


def test_newest_complete_packet_and_drop_rule_on_the_paper_cycle():
    schedule = paper_schedule(8)
    network = CommsNetwork(schedule, payloads=True)
    rng = np.random.default_rng(3)
    sent = []
    for _ in range(30):
        sent.append(random_entries(rng, network.partners()))
        network.step(sent[-1])
        for i in range(8):
            store = network.store(i)
            newest = store.newest_complete()
            assert newest is not None or network.step_index < 3
            if newest is not None:
                k, entries = newest
                assert entries.tobytes() == sent[k].tobytes()
                assert min(store.steps()) == k
                assert all(not store.is_complete(later) for later in store.steps() if later > k)


def test_window_grows_under_heavy_loss_and_keeps_every_live_packet():
    schedule = knodel_schedule(12)
    fast = CommsNetwork(schedule, loss=0.95, rng=np.random.default_rng(7))
    history = []
    for _ in range(120):
        history.append({(int(a), int(b)) for a, b in fast.links()})
        fast.step()
    newest, holdings = reference_holdings(12, history)
    assert len(fast._steps) > 16
    np.testing.assert_array_equal(fast.newest_complete, newest)
    for i in range(12):
        assert {k: set(np.flatnonzero(fast.store(i).holds(k))) for k in holdings[i]} == \
            holdings[i]


@pytest.mark.parametrize("payloads", [False, True])
def test_messages_carry_the_senders_live_packets_oldest_first(payloads):
    network = CommsNetwork(paper_schedule(6), payloads=payloads)
    rng = np.random.default_rng(5)
    for _ in range(10):
        network.step(random_entries(rng, network.partners()))
    for uav in range(6):
        sender, packets = decode_message(network.message(uav))
        store = network.store(uav)
        assert sender == uav
        assert [k for k, _ in packets] == store.steps()
        assert packets[0][0] == network.newest_complete[uav]
        for k, entries in packets:
            assert entries.tobytes() == store.entries(k).tobytes()


def test_bad_arguments():
    with pytest.raises(CoopnavError, match=r"\[0, 1\)"):
        CommsNetwork(paper_schedule(4), loss=1.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="Generator"):
        CommsNetwork(paper_schedule(4), loss=0.1)
    network = CommsNetwork(paper_schedule(4))
    with pytest.raises(ValueError, match="4 entries"):
        network.step(np.zeros(3, dtype=network._truth.dtype))
    with pytest.raises(IndexError):
        network.store(4)


@pytest.mark.parametrize("payloads", [False, True])
def test_a_dropped_packet_keeps_what_the_store_held_until_the_next_step(payloads):
    """After each step, a packet older than the newest complete one is gone from the store,
    and ``dropped_entries`` gives what the store held of it when it went: at least what it held
    after the step before, from the step's measured entries, and nothing of packets kept."""
    n = 7
    network = CommsNetwork(make_schedule("paper", n), loss=0.3, rng=np.random.default_rng(2),
                           payloads=payloads)
    rng = np.random.default_rng(4)
    before: dict[tuple[int, int], np.ndarray] = {}
    truth = {}
    drops = 0
    for step in range(80):
        entries = make_entries(rng.normal(50, 1, n), rng.normal(0, 0.01, n),
                               rng.normal(1000, 1, n), rng.normal(0, 100, n), np.full(n, -1))
        network.step(entries)
        truth[step] = entries
        for uav in range(n):
            store = network.store(uav)
            for (who, k), held in before.items():
                if who != uav:
                    continue
                dropped = store.dropped_entries(k)
                if k in store.steps():
                    assert dropped is None
                    continue
                if k < network.newest_complete[uav] and held.size:
                    assert dropped is not None
                    assert set(held["uav"].tolist()) <= set(dropped["uav"].tolist())
                    uavs = dropped["uav"].astype(int)
                    np.testing.assert_array_equal(dropped["magnetic_nt"],
                                                  truth[k]["magnetic_nt"][uavs])
                    drops += 1
        before = {(uav, k): network.store(uav).entries(k)
                  for uav in range(n) for k in network.store(uav).steps()}
    assert drops > 50


@pytest.mark.parametrize("payloads", [False, True])
def test_reads_are_the_steps_own_shared_by_stores_that_hold_the_same(payloads):
    """Each step's reads give that step's entries (slots are reused as packets drop), are
    read-only, and stores holding the same entries share one read (without payloads; with
    them each store has its own decoded copies)."""
    n = 6
    network = CommsNetwork(make_schedule("paper", n), payloads=payloads)
    rng = np.random.default_rng(9)
    sent, shared = [], 0
    for _ in range(40):
        sent.append(random_entries(rng, network.partners()))
        network.step(sent[-1])
        reads: dict[tuple[int, bytes], np.ndarray] = {}
        for uav in range(n):
            store = network.store(uav)
            for k in store.steps():
                entries = store.entries(k)
                held = np.flatnonzero(store.holds(k))
                assert entries.tobytes() == sent[k][held].tobytes(), (uav, k)
                assert not entries.flags.writeable
                key = (k, held.tobytes())
                if key in reads:
                    assert (reads[key] is entries) != payloads, (uav, k)
                    shared += 1
                reads.setdefault(key, entries)
    assert len(network._steps) < 40  # the slots were reused
    assert shared > 100
