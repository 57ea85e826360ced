"""Packet stores against brute-force propagation, with payloads really encoded and decoded."""

from __future__ import annotations

import hypothesis.strategies as st
import numpy as np
import pytest
from comms_helpers import ReferenceStores, is_complete, schedules
from hypothesis import given, settings

from coopnav.comms import (
    CommsNetwork,
    decode_message,
    knodel_schedule,
    make_entries,
    make_schedule,
    paper_schedule,
    worst_rounds,
)
from coopnav.errors import CoopnavError

#: The fields of an entry its UAV measured (the network adds the lag).
MEASURED = ("uav", "partner", "speed_mps", "yaw_rate_rps", "range_m", "magnetic_nt")


def random_entries(rng: np.random.Generator, partner: np.ndarray) -> np.ndarray:
    n = len(partner)
    return make_entries(rng.normal(50, 10, n), rng.normal(0, 0.01, n),
                        rng.uniform(900, 1100, n), rng.normal(0, 200, n), partner)


def run_pair(schedule, loss, seed, steps):
    """A fast and a payload network, same seed, beside the set reference; returns all three
    and the entries sent (with the lags the reference gives them)."""
    fast = CommsNetwork(schedule, loss=loss, rng=np.random.default_rng(seed))
    real = CommsNetwork(schedule, loss=loss, rng=np.random.default_rng(seed), payloads=True)
    reference = ReferenceStores(schedule.n)
    values = np.random.default_rng(seed + 1)
    sent = []
    for _ in range(steps):
        links = fast.links()
        np.testing.assert_array_equal(real.links(), links)
        entries = random_entries(values, fast.partners())
        fast.step(entries)
        real.step(entries)
        reference.step({(int(a), int(b)) for a, b in links})
        entries["lag"] = reference.lags[-1]
        sent.append(entries)
        np.testing.assert_array_equal(real.last_exchange_bytes, fast.last_exchange_bytes)
        for network in (fast, real):
            check_against_reference(network, reference, sent)
    return fast, real, reference, sent


def check_against_reference(network, reference, sent):
    """Every packet a store holds holds all that reached it; one it no longer holds had
    been filtered there (a packet is forgotten only once every UAV has filtered it); the
    entries read are those sent; ready and newest complete steps are the reference's."""
    np.testing.assert_array_equal(network.newest_complete, reference.newest_complete)
    np.testing.assert_array_equal(network.ready_through, reference.ready)
    for i in range(network.n):
        store = network.store(i)
        for k in range(network.step_index):
            held = np.flatnonzero(store.holds(k))
            if held.size:
                assert set(held) == reference.holds(i, k), (i, k)
                assert store.entries(k).tobytes() == sent[k][held].tobytes(), (i, k)
            else:
                assert k <= reference.ready[i] or not reference.holds(i, k), (i, k)
        assert is_complete(store, network.newest_complete[i]) or network.newest_complete[i] < 0


@settings(max_examples=60, deadline=None)
@given(schedule=schedules(), loss=st.sampled_from([0.0, 0.2, 0.5, 0.8]),
       seed=st.integers(0, 2**16), steps=st.integers(1, 40))
def test_stores_hold_exactly_what_reached_them(schedule, loss, seed, steps):
    run_pair(schedule, loss, seed, steps)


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


def test_a_packet_is_forgotten_once_every_uav_has_filtered_it():
    """Without loss, on the paper's cycle at odd and even N, a store forgets each packet
    within a few rounds of every UAV filtering it, and keeps its newest complete one."""
    for n in (7, 8, 15):
        schedule = paper_schedule(n)
        network = CommsNetwork(schedule, payloads=True)
        rng = np.random.default_rng(3)
        rounds = worst_rounds(schedule)
        for _ in range(12 * schedule.period + 4 * rounds):
            network.step(random_entries(rng, network.partners()))
            everywhere = int(network.ready_through.min())
            for i in range(n):
                store = network.store(i)
                assert network.newest_complete[i] in [*store.steps(), -1]
                assert all(k > everywhere - 2 * rounds or k == network.newest_complete[i]
                           for k in store.steps()), (n, i, store.steps())
        assert len(network._steps) <= 8 * rounds


def test_window_grows_under_heavy_loss_and_keeps_every_packet_until_filtered():
    schedule = knodel_schedule(12)
    fast = CommsNetwork(schedule, loss=0.95, rng=np.random.default_rng(7))
    reference = ReferenceStores(12)
    sent = []
    for _ in range(120):
        links = {(int(a), int(b)) for a, b in fast.links()}
        entries = random_entries(np.random.default_rng(len(sent)), fast.partners())
        fast.step(entries)
        reference.step(links)
        entries["lag"] = reference.lags[-1]
        sent.append(entries)
    assert len(fast._steps) > 16
    check_against_reference(fast, reference, sent)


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
        assert network.newest_complete[uav] in [k for k, _ in packets]
        for k, entries in packets:
            assert entries.tobytes() == store.entries(k).tobytes()


def test_a_message_to_a_partner_leaves_out_what_the_partner_has_filtered():
    """Packets sent to a partner that has filtered them would add nothing to its store: a
    message to it leaves them out (and the stores still hold all that reached them, as the
    reference test checks), which saves radio bytes once the group is under way."""
    network = CommsNetwork(paper_schedule(9), payloads=True)
    rng = np.random.default_rng(6)
    saved = 0
    for _ in range(40):
        network.step(random_entries(rng, network.partners()))
        for uav in range(9):
            _, everything = decode_message(network.message(uav))
            for to in set(range(9)) - {uav}:
                _, packets = decode_message(network.message(uav, to))
                filtered = network.ready_through[to]
                assert {k for k, _ in everything} - {k for k, _ in packets} <= set(
                    range(filtered + 1))
                assert all(is_complete(network.store(to), k) for k, _ in everything
                           if k not in dict(packets) and network.store(to).holds(k).any())
                saved += len(everything) - len(packets)
    assert saved > 0


@pytest.mark.parametrize("arguments, message", [
    ({"loss": 1.0, "rng": np.random.default_rng(0)},
     r"^CommsNetwork: loss 1\.0 is not a probability in \[0, 1\); give one below 1$"),
    ({"loss": float("nan"), "rng": np.random.default_rng(0)}, r"^CommsNetwork: loss nan is not"),
    ({"loss": 0.1}, r"^CommsNetwork: loss 0\.1 needs rng, a seeded numpy Generator "
                    r"\(numpy\.random\.default_rng\(seed\)\)$"),
    ({"silence_timeout_steps": 0}, r"^CommsNetwork: silence_timeout_steps 0 must be an integer "
                                   r">= 1, or None for no timeout$"),
    ({"losses": [(4, 10)]}, r"^CommsNetwork: losses: UAV 4 is not one of the group's 0\.\.3$"),
    ({"losses": [(-1, 10)]}, r"^CommsNetwork: losses: UAV -1 is not one"),
    ({"outages": [(0, 5, [0, 7])]},
     r"^CommsNetwork: outages: UAV 7 is not one of the group's 0\.\.3$"),
])
def test_bad_arguments_are_user_errors_that_say_what_to_do(arguments, message):
    with pytest.raises(CoopnavError, match=message):
        CommsNetwork(paper_schedule(4), **arguments)


def test_bad_calls():
    network = CommsNetwork(paper_schedule(4))
    with pytest.raises(ValueError, match="4 entries"):
        network.step(np.zeros(3, dtype=network._truth.dtype))
    with pytest.raises(IndexError):
        network.store(4)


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
                for name in MEASURED:
                    assert entries[name].tobytes() == sent[k][held][name].tobytes(), (uav, k)
                assert not entries.flags.writeable
                key = (k, held.tobytes())
                if key in reads:
                    assert (reads[key] is entries) != payloads, (uav, k)
                    shared += 1
                reads.setdefault(key, entries)
    assert len(network._steps) < 40  # the slots were reused
    assert shared > 100
