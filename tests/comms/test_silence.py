"""Lost UAVs and silence: a UAV that stops sending is left out of the group by every store
after the silence timeout, with no oracle, and the packets complete again without it."""

from __future__ import annotations

import numpy as np
import pytest
from comms_helpers import is_complete

from coopnav.comms import CommsNetwork, make_schedule

TIMEOUT = 12


def fly(network: CommsNetwork, steps: int) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Step ``network``; return per UAV pair the newest step of j's entries UAV i ever held
    (read through the public stores), the newest complete packet after each step, and the
    links of each step."""
    n = network.n
    newest_held = np.full((n, n), -1)
    complete, links = [], []
    for _ in range(steps):
        links.append(network.links().copy())
        network.step()
        for i in range(n):
            store = network.store(i)
            for step in store.steps():
                held = store.holds(step)
                newest_held[i, held] = np.maximum(newest_held[i, held], step)
        complete.append(network.newest_complete.copy())
    return newest_held, np.array(complete), links


@pytest.mark.parametrize(("n", "schedule", "loss"), [(8, "paper", 0.0), (16, "paper", 0.2),
                                                     (16, "knodel", 0.3)])
def test_nobody_is_left_out_while_everyone_talks(n, schedule, loss):
    def network(timeout):
        return CommsNetwork(make_schedule(schedule, n), loss=loss,
                            rng=np.random.default_rng(3), silence_timeout_steps=timeout)

    watched, plain = network(3 * TIMEOUT), network(None)
    _, watched_complete, _ = fly(watched, 300)
    _, plain_complete, _ = fly(plain, 300)
    assert (watched.declared_lost == -1).all()
    assert np.array_equal(watched_complete, plain_complete)


@pytest.mark.parametrize(("n", "lost", "at"), [(8, 3, 40), (16, 0, 25), (5, 4, 60)])
def test_a_lost_uav_is_left_out_by_every_store_after_the_timeout(n, lost, at):
    network = CommsNetwork(make_schedule("paper", n), losses=[(lost, at)],
                           silence_timeout_steps=TIMEOUT)
    newest_held, complete, links = fly(network, at + 6 * TIMEOUT)
    assert not any(np.isin(lost, pairs) for pairs in links[at:])
    assert any(np.isin(lost, pairs).any() for pairs in links[:at])
    survivors = np.flatnonzero(np.arange(n) != lost)
    declared = network.declared_lost[survivors]
    # Each survivor drops it one timeout after the newest of its entries it ever held, and
    # drops nobody else.
    assert np.array_equal(declared[:, lost], newest_held[survivors, lost] + TIMEOUT + 1)
    assert (np.delete(declared, lost, axis=1) == -1).all()
    assert (newest_held[survivors, lost] < at).all()
    for row, uav in enumerate(survivors):
        assert not network.members(uav)[lost]
        stalled = complete[at:declared[row, lost], uav]
        assert (stalled < at).all()  # no packet after the loss completes without it ...
        assert complete[-1, uav] >= len(complete) - 1 - TIMEOUT  # ... and then they do again
        store = network.store(uav)
        newest = int(complete[-1, uav])
        assert is_complete(store, newest) and not store.holds(newest)[lost]


def test_without_a_timeout_a_lost_uav_stalls_every_packet():
    n, lost, at = 8, 5, 30
    network = CommsNetwork(make_schedule("paper", n), losses=[(lost, at)])
    _, complete, _ = fly(network, 200)
    assert (complete[-1] < at).all()
    assert (network.declared_lost == -1).all()


def test_an_outage_shorter_than_the_timeout_leaves_everyone_in():
    n = 8
    short = CommsNetwork(make_schedule("paper", n), outages=[(20, 20 + TIMEOUT // 2, range(n))],
                         silence_timeout_steps=TIMEOUT)
    fly(short, 120)
    assert (short.declared_lost == -1).all()
    long = CommsNetwork(make_schedule("paper", n), outages=[(20, 20 + 4 * TIMEOUT, range(n))],
                        silence_timeout_steps=TIMEOUT)
    _, complete, _ = fly(long, 120)
    off_diagonal = ~np.eye(n, dtype=bool)
    assert (long.declared_lost[off_diagonal] > 20).all()
    assert (np.diag(long.declared_lost) == -1).all()
    # Alone for good: each store completes its own packets at once.
    assert np.array_equal(complete[-1], np.full(n, 119))
