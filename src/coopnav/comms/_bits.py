"""Compiled steps of the packet stores' bitmasks (:class:`coopnav.comms.CommsNetwork`).

``held`` is ``(window, n, words)``: bit j of UAV i's words in the slot of step k says that
UAV i holds d_k^(j). These loops do in one pass what the array expressions did in a dozen
NumPy calls a step, with the same results (the stores are tested against a plain-Python
reference, :mod:`tests.comms.comms_helpers`).
"""

import numba
import numpy as np


@numba.njit(cache=True)
def exchange_pairs(held, steps, known, first, second, header, packet_header, entry):
    """Each linked pair exchanges its stores (the links are disjoint): a UAV sends its partner
    what :func:`sendable` gives, knowing it has filtered every packet through ``known`` (both
    ways in one pass over the packets, oldest first); the partner adds what it is sent.
    Returns per link the encoded bytes sent both ways: per message a header, per packet sent
    a header and ``entry`` bytes an entry."""
    window, _, words = held.shape
    sizes = np.full(first.size, 2 * header, dtype=np.int64)
    newest = steps.max()
    lacking = np.zeros((2, words), dtype=np.uint64)
    sent = np.zeros((2, words), dtype=np.uint64)
    for link in range(first.size):
        pair = (first[link], second[link])
        after = (known[pair[0], pair[1]], known[pair[1], pair[0]])
        lacking[:] = 0
        for step in range(max(min(after) + 1, newest - window + 1), newest + 1):
            slot = step % window
            if steps[slot] != step:
                continue
            for side in range(2):
                sent[side] = 0
                if step > after[side]:
                    _send(held[slot, pair[side]], lacking[side], sent[side])
                    count = _count(sent[side])
                    if count:
                        sizes[link] += packet_header + entry * count
            for w in range(words):
                held[slot, pair[0], w] |= sent[1, w]
                held[slot, pair[1], w] |= sent[0, w]
    return sizes


@numba.njit(cache=True)
def sendable(held, steps, sender, after):
    """``(window, words)``: the entries UAV ``sender`` sends a partner that has filtered every
    packet through step ``after``, as far as it knows: those of its packets after ``after``,
    less the entries of a UAV x newer than such a packet it holds without x's entry.

    So every store gets x's entries in step order. A store that has left x out of its group
    filters its packets without x's entries, and a partner that knows it has filtered them
    sends it nothing of them; the newer entries of x it gets later would otherwise bring news
    of x to UAVs that still count x but lack its older entry, and that packet would time out
    without x's entry while they count x. Live steps lie within the last ``window`` (a slot
    is reused only once no store holds its packet)."""
    window, _, words = held.shape
    out = np.zeros((window, words), dtype=np.uint64)
    lacking = np.zeros(words, dtype=np.uint64)
    newest = steps.max()
    for step in range(max(after + 1, newest - window + 1), newest + 1):
        slot = step % window
        if steps[slot] == step:
            _send(held[slot, sender], lacking, out[slot])
    return out


@numba.njit(cache=True)
def _send(holds, lacking, out):
    """One packet of :func:`sendable`, the packets taken oldest first: ``out`` is what the
    sender holds of it (``holds``) less the entries of the UAVs in ``lacking``, the UAVs
    missing from an older packet it sent; if it holds any of this packet, the UAVs missing
    from it join ``lacking``."""
    any_held = False
    for w in range(holds.size):
        out[w] = holds[w] & ~lacking[w]
        any_held |= holds[w] != 0
    if any_held:
        for w in range(holds.size):
            lacking[w] |= ~holds[w]


@numba.njit(cache=True)
def message_sizes(held, steps, header, packet_header, entry):
    """Per UAV the encoded bytes of a message of all its live packets (full exchange): a
    header, and for each live packet it holds entries of, a packet header and ``entry``
    bytes per entry."""
    window, n, _ = held.shape
    out = np.full(n, header, dtype=np.int64)
    for slot in range(window):
        if steps[slot] < 0:
            continue
        for uav in range(n):
            count = _count(held[slot, uav])
            if count:
                out[uav] += packet_header + entry * count
    return out


@numba.njit(cache=True)
def _count(words):
    """How many entries the bitmask ``words`` marks."""
    count = 0
    for word in words:
        while word:
            word &= word - np.uint64(1)
            count += 1
    return count


@numba.njit(cache=True)
def settle(held, steps, stamp, expected, now, timeout, newest_complete, ready_through, known):
    """The stores' bookkeeping after the exchange of step ``now``, for every UAV i:

    1. ``known[i, j]``: the newest step through which UAV i has heard that UAV j filtered
       every packet (``stamp`` of the entries of j that i holds: their step less their lag);
    2. ``newest_complete[i]``: its newest packet holding every UAV it counts (``expected``);
    3. ``ready_through[i]``: the newest step through which every packet is complete there, or
       timed out (``timeout`` steps old; -1: never), so its filters may take them in order;
    4. it forgets each packet that every UAV has filtered, as far as it knows (those it has
       left out too: they may still count it and need its entries), and each packet older
       than the timeout; never its newest complete one (the stand-in for entries never
       received, and what it sends to bring others up).
    """
    window, n, words = held.shape
    for slot in range(window):
        if steps[slot] < 0:
            continue
        for uav in range(n):
            for other in range(n):
                holds = (held[slot, uav, other // 64] >> np.uint64(other % 64)) & np.uint64(1)
                if holds and stamp[slot, other] > known[uav, other]:
                    known[uav, other] = stamp[slot, other]
    for uav in range(n):
        for slot in range(window):
            step = steps[slot]
            if step > newest_complete[uav] and _complete(held, slot, uav, expected):
                newest_complete[uav] = step
        while ready_through[uav] < now:
            step = ready_through[uav] + 1
            slot = step % window
            held_here = steps[slot] == step and _complete(held, slot, uav, expected)
            if not (held_here or (timeout >= 0 and step <= now - timeout)):
                break
            ready_through[uav] = step
        floor = now
        for other in range(n):
            floor = min(floor, known[uav, other])
        for slot in range(window):
            step = steps[slot]
            if step < 0 or step == newest_complete[uav]:
                continue
            if step <= floor or (timeout >= 0 and step < now - timeout):
                for w in range(words):
                    held[slot, uav, w] = 0


@numba.njit(cache=True)
def _complete(held, slot, uav, expected):
    """Whether UAV ``uav`` holds the entries of ``slot`` of every UAV it counts."""
    for w in range(held.shape[2]):
        if held[slot, uav, w] & expected[uav, w] != expected[uav, w]:
            return False
    return True


@numba.njit(cache=True)
def silent(held, steps, expected, newest_complete, horizon, own_word, own_bit):
    """``(n, words)``: the UAVs each UAV counts but has no news of since step ``horizon``
    (no entry of such a step held, and no complete packet of one; never itself)."""
    window, n, words = held.shape
    out = expected.copy()
    for uav in range(n):
        if newest_complete[uav] >= horizon:
            for w in range(words):
                out[uav, w] = 0
            continue
        out[uav, own_word[uav]] &= ~own_bit[uav]
        for slot in range(window):
            if steps[slot] >= horizon:
                for w in range(words):
                    out[uav, w] &= ~held[slot, uav, w]
    return out
