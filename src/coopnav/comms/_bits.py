"""Compiled steps of the packet stores' bitmasks (:class:`coopnav.comms.CommsNetwork`).

``held`` is ``(window, n, words)``: bit j of UAV i's words in the slot of step k says that
UAV i holds d_k^(j). These loops do in one pass what the array expressions did in a dozen
NumPy calls a step, with the same results (the stores are tested against a plain-Python
reference, :mod:`tests.comms.comms_helpers`).
"""

import numba
import numpy as np


@numba.njit(cache=True)
def message_sizes(held, steps, header, packet_header, entry):
    """Per UAV the encoded bytes of its message: a header, and for each live packet it holds
    entries of, a packet header and ``entry`` bytes per entry."""
    window, n, words = held.shape
    out = np.full(n, header, dtype=np.int64)
    for slot in range(window):
        if steps[slot] < 0:
            continue
        for uav in range(n):
            count = 0
            for w in range(words):
                word = held[slot, uav, w]
                while word:
                    word &= word - np.uint64(1)
                    count += 1
            if count:
                out[uav] += packet_header + entry * count
    return out


@numba.njit(cache=True)
def exchange_pairs(held, first, second):
    """Each linked pair ends with the union of its two stores (the links are disjoint)."""
    window, _, words = held.shape
    for link in range(first.size):
        a = first[link]
        b = second[link]
        for slot in range(window):
            for w in range(words):
                union = held[slot, a, w] | held[slot, b, w]
                held[slot, a, w] = union
                held[slot, b, w] = union


@numba.njit(cache=True)
def complete_and_drop(held, steps, expected, newest_complete, dropped_uav, dropped_step,
                      dropped_held):
    """Advance each UAV's newest complete packet (all the bits of ``expected[uav]`` held),
    then clear its packets older than that, recording what it held of each in ``dropped_*``;
    returns how many were recorded."""
    window, n, words = held.shape
    for slot in range(window):
        step = steps[slot]
        if step < 0:
            continue
        for uav in range(n):
            if step <= newest_complete[uav]:
                continue
            complete = True
            for w in range(words):
                if held[slot, uav, w] & expected[uav, w] != expected[uav, w]:
                    complete = False
                    break
            if complete:
                newest_complete[uav] = step
    count = 0
    for slot in range(window):
        step = steps[slot]
        if step < 0:
            continue
        for uav in range(n):
            if step >= newest_complete[uav]:
                continue
            any_held = False
            for w in range(words):
                if held[slot, uav, w]:
                    any_held = True
            if not any_held:
                continue
            dropped_uav[count] = uav
            dropped_step[count] = step
            for w in range(words):
                dropped_held[count, w] = held[slot, uav, w]
                held[slot, uav, w] = 0
            count += 1
    return count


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
