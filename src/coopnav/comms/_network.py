"""The packet stores of all UAVs, stepped together over a schedule, with optional link loss.

Each UAV keeps the paper's shared-information store (Yang et al., 2020, sec. IV): packets
D_k of entries d_k^(j). At step k (see :mod:`coopnav.comms._propagation` for the order):

1. every UAV puts its own entry d_k^(i) into its store;
2. the partners of ``matching(k)`` whose link is up send each other everything they hold
   but the packets the partner has filtered, as far as the sender knows, and no entry of a
   UAV newer than a packet sent without that UAV's entry (so both end with the union of what
   either may still need, and every store gets each UAV's entries in step order); for
   ``full_exchange`` every UAV sends all it holds to all at once;
3. a packet holding the entries of all the UAVs a UAV counts in the group is complete. A
   UAV's filters take the packets in step order, each once it is complete or timed out (as
   old as the silence timeout): ``ready_through`` is the newest step through which they may.
   A UAV forgets (and no longer sends) a packet once every UAV of the group has filtered it,
   as far as it knows (each entry carries its UAV's lag), those it has left out of its group
   too (they may still count it), or once it is older than the timeout; it keeps its newest
   complete packet. The paper drops every packet older than the newest complete one instead,
   which loses, at odd N, the ranges of packets that complete late (docs/method.md section
   2): here no packet is forgotten before it reached every UAV.

A UAV counts every UAV in the group until it has heard nothing of it for longer than the
silence timeout: no entry of it of a step at most that old, nor a complete packet of one. It
then leaves it out for good, so its packets complete without it (no oracle: a lost UAV and one
cut off for that long look the same). A lost UAV (``losses``) puts no entry in and has no
links. Since a store gets a UAV x's entries in step order and keeps them until every UAV has
filtered them, one that lacks x's entry of a packet as old as the timeout has no news of x
since: a packet times out missing x's entry exactly when x is left out, in the same step.

The stores of all UAVs live in one array of bitmasks ``(window, n, words)``: bit j of UAV
i's row in the slot of step k says that UAV i holds d_k^(j). A step is then a handful of
array operations for all N UAVs instead of N Python objects; :class:`PacketStore` is one
UAV's view of it. With ``payloads=True`` the network really encodes every message
(:mod:`coopnav.comms._payload`) and a UAV's store is filled only from what it decoded, so
tests can show that no UAV holds data it was not sent; the default counts the same bytes
from the bitmasks without building messages.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np
from numpy.typing import NDArray

from coopnav.comms import _bits
from coopnav.comms._payload import (
    ENTRY_BYTES,
    ENTRY_DTYPE,
    MAX_LAG,
    MESSAGE_HEADER_BYTES,
    PACKET_HEADER_BYTES,
    Packet,
    decode_message,
    encode_message,
)
from coopnav.comms._schedule import IDLE, Schedule
from coopnav.errors import CoopnavError

_WORD_BITS = 64
_INITIAL_WINDOW = 16


def make_entries(
    speed_mps: NDArray[np.floating], yaw_rate_rps: NDArray[np.floating],
    range_m: NDArray[np.floating], magnetic_nt: NDArray[np.floating],
    partner: NDArray[np.integer],
) -> NDArray[np.void]:
    """The step's entries d_k^(0..n-1) as an :data:`ENTRY_DTYPE` array (float32 on the wire)."""
    entries = np.zeros(len(speed_mps), dtype=ENTRY_DTYPE)
    entries["uav"] = np.arange(len(speed_mps))
    entries["partner"] = partner
    entries["speed_mps"] = speed_mps
    entries["yaw_rate_rps"] = yaw_rate_rps
    entries["range_m"] = range_m
    entries["magnetic_nt"] = magnetic_nt
    return entries


class CommsNetwork:
    """All N packet stores stepped over a schedule.

    Parameters
    ----------
    schedule
        Who exchanges with whom at each step.
    loss
        Probability in [0, 1) that a link fails at a step (the pair does not exchange, nor
        range); independent per link and step.
    rng
        The generator of the link failures; required when ``loss > 0``.
    outages
        Windows of failed links, ``(first step, stop step, UAVs)``: at steps
        ``first <= k < stop`` no two of the UAVs can exchange or range.
    losses
        UAVs lost, ``(UAV, first step)``: from that step on the UAV has no links and puts no
        entry in.
    silence_timeout_steps
        Steps without news of a UAV after which a UAV leaves it out of its group; ``None``:
        never (every packet needs all N entries).
    payloads
        Encode and decode every message and keep each UAV's decoded copies (slower; for
        verification and for estimators that read values from the stores).

    Raises
    ------
    CoopnavError
        ``loss`` is not in [0, 1) or comes without ``rng``, ``silence_timeout_steps`` is
        below 1, or ``outages`` or ``losses`` name a UAV outside the group.

    Attributes
    ----------
    step_index
        The next step to run (= steps run so far).
    newest_complete
        Per UAV, the step of its newest complete packet, -1 before the first.
    last_exchange_bytes
        Per link up at the last step, the encoded bytes sent both ways.
    ready_through
        Per UAV, the newest step through which every packet is complete in its store or timed
        out, -1 before the first: its filters may take the packets up to it, in order.
    declared_lost
        ``(N, N)``: the step at which UAV i left UAV j out of its group for silence, -1 while
        it counts it.
    """

    def __init__(self, schedule: Schedule, *, loss: float = 0.0,
                 rng: np.random.Generator | None = None, payloads: bool = False,
                 outages: Sequence[tuple[int, int, Collection[int]]] = (),
                 losses: Sequence[tuple[int, int]] = (),
                 silence_timeout_steps: int | None = None) -> None:
        if not 0.0 <= loss < 1.0:
            raise CoopnavError(f"CommsNetwork: loss {loss!r} is not a probability in [0, 1); "
                               "give one below 1")
        if loss > 0.0 and rng is None:
            raise CoopnavError(f"CommsNetwork: loss {loss!r} needs rng, a seeded numpy "
                               "Generator (numpy.random.default_rng(seed))")
        if silence_timeout_steps is not None and silence_timeout_steps < 1:
            raise CoopnavError(f"CommsNetwork: silence_timeout_steps {silence_timeout_steps!r} "
                               "must be an integer >= 1, or None for no timeout")
        self.schedule = schedule
        self.n = schedule.n
        self.loss = float(loss)
        self.payloads = payloads
        self._rng = rng
        self._outages: list[tuple[int, int, NDArray[np.bool_]]] = []
        for first, stop, uavs in outages:
            cut = np.zeros(self.n, dtype=bool)
            cut[[self._uav(uav, "outages") for uav in uavs]] = True
            self._outages.append((int(first), int(stop), cut))
        self._lost_from = np.full(self.n, np.iinfo(np.int64).max, dtype=np.int64)
        for uav, first in losses:
            self._lost_from[self._uav(uav, "losses")] = first
        self._timeout = silence_timeout_steps
        self.declared_lost = np.full((self.n, self.n), -1, dtype=np.int64)
        self.step_index = 0
        self.newest_complete = np.full(self.n, -1, dtype=np.int64)
        self.ready_through = np.full(self.n, -1, dtype=np.int64)
        # known[i, j]: the newest step through which UAV i knows UAV j has filtered.
        self._known = np.full((self.n, self.n), -1, dtype=np.int64)
        self.last_exchange_bytes = np.zeros(0, dtype=np.int64)
        words = -(-self.n // _WORD_BITS)
        self._full = np.zeros(words, dtype=np.uint64)
        for word in range(words):
            bits = min(_WORD_BITS, self.n - word * _WORD_BITS)
            self._full[word] = np.uint64(0xFFFFFFFFFFFFFFFF) >> np.uint64(_WORD_BITS - bits)
        self._expected = np.tile(self._full, (self.n, 1))
        uavs = np.arange(self.n)
        self._own_word = uavs // _WORD_BITS
        self._own_bit = np.left_shift(np.uint64(1), (uavs % _WORD_BITS).astype(np.uint64))
        self._all_pairs = np.array([(i, j) for i in range(self.n) for j in range(i + 1, self.n)],
                                   dtype=np.intp).reshape(-1, 2)
        self._links: NDArray[np.intp] | None = None
        # The entries read from the stores since the last step, by slot, store (with
        # payloads) and bitmask: the stores of a group usually hold the same packets.
        self._reads: dict[tuple[int, int, bytes], NDArray[np.void]] = {}
        self._allocate(_INITIAL_WINDOW)

    def _uav(self, uav: int, where: str) -> int:
        """``uav`` checked to be one of the group's.

        Raises
        ------
        CoopnavError
            It is not.
        """
        if not 0 <= uav < self.n:
            raise CoopnavError(f"CommsNetwork: {where}: UAV {uav} is not one of the group's "
                               f"0..{self.n - 1}")
        return int(uav)

    def _allocate(self, window: int) -> None:
        self._steps = np.full(window, -1, dtype=np.int64)
        self._held = np.zeros((window, self.n, len(self._full)), dtype=np.uint64)
        self._truth = np.zeros((window, self.n), dtype=ENTRY_DTYPE)
        # The step through which each entry's UAV had filtered: its step less its lag.
        self._stamp = np.full((window, self.n), -1, dtype=np.int64)
        self._copies = np.zeros((window, self.n, self.n) if self.payloads else (0, 0, 0),
                                dtype=ENTRY_DTYPE)

    def _grow(self) -> None:
        """Double the window, keeping every live packet in the slot of its step."""
        steps, held, truth, copies = self._steps, self._held, self._truth, self._copies
        stamp = self._stamp
        self._allocate(2 * len(steps))
        used = np.flatnonzero(steps >= 0)
        slots = steps[used] % len(self._steps)
        self._steps[slots] = steps[used]
        self._held[slots] = held[used]
        self._truth[slots] = truth[used]
        self._stamp[slots] = stamp[used]
        if self.payloads:
            self._copies[slots] = copies[used]

    def links(self) -> NDArray[np.intp]:
        """The pairs ``(m, 2)`` whose link is up at the current step (drawn once per step).

        For a pairwise schedule they are the step's matching less its failed links; for full
        exchange, all pairs less the failed ones.
        """
        if self._links is None:
            if self.schedule.full_exchange:
                pairs = self._all_pairs
            else:
                first, second = self.schedule.pair_index[self.step_index % self.schedule.period]
                pairs = np.stack([first, second], axis=1)
            if self.loss > 0.0:
                assert self._rng is not None
                pairs = pairs[self._rng.random(len(pairs)) >= self.loss]
            for start_step, stop_step, cut in self._outages:
                if start_step <= self.step_index < stop_step:
                    pairs = pairs[~(cut[pairs[:, 0]] & cut[pairs[:, 1]])]
            down = self._lost_from <= self.step_index
            if down.any():
                pairs = pairs[~(down[pairs[:, 0]] | down[pairs[:, 1]])]
            self._links = pairs
        return self._links

    def ranging_pairs(self) -> NDArray[np.intp]:
        """The pairs that range at the current step: the schedule's matching, links up."""
        links = self.links()
        if not self.schedule.full_exchange:
            return links
        first, second = self.schedule.pair_index[self.step_index % self.schedule.period]
        up = np.zeros((self.n, self.n), dtype=bool)
        up[links[:, 0], links[:, 1]] = True
        keep = up[first, second]
        return np.stack([first[keep], second[keep]], axis=1)

    def partners(self) -> NDArray[np.int64]:
        """Each UAV's ranging partner at the current step, :data:`IDLE` if none or link down."""
        partner = np.full(self.n, IDLE, dtype=np.int64)
        pairs = self.ranging_pairs()
        partner[pairs[:, 0]] = pairs[:, 1]
        partner[pairs[:, 1]] = pairs[:, 0]
        return partner

    def step(self, entries: NDArray[np.void] | None = None) -> None:
        """Run one communication step: own entries in, exchange over the links, drop.

        Parameters
        ----------
        entries
            The step's :data:`ENTRY_DTYPE` records, one per UAV in order (see
            :func:`make_entries`); ``None`` tracks holdings only (values are NaN).
        """
        links = self.links()
        self._reads = {}
        slot = self._open_slot(self.step_index)
        if entries is None:
            own = np.zeros(self.n, dtype=ENTRY_DTYPE)
            for name in ("speed_mps", "yaw_rate_rps", "range_m", "magnetic_nt"):
                own[name] = np.nan
            own["partner"] = self.partners()
        else:
            own = np.asarray(entries, dtype=ENTRY_DTYPE).copy()
            if own.shape != (self.n,):
                raise ValueError(f"expected {self.n} entries, got shape {own.shape}")
        own["uav"] = np.arange(self.n)
        own["lag"] = np.minimum(self.step_index - self.ready_through, MAX_LAG)
        self._truth[slot] = own
        self._stamp[slot] = self.step_index - own["lag"].astype(np.int64)
        alive = np.flatnonzero(self._lost_from > self.step_index)
        self._held[slot, alive, self._own_word[alive]] = self._own_bit[alive]
        if self.payloads:
            self._copies[slot, alive, alive] = own[alive]
            self._exchange_payloads(links)
        else:
            self._exchange_bits(links)
        _bits.settle(self._held, self._steps, self._stamp, self._expected, self.step_index,
                     -1 if self._timeout is None else self._timeout, self.newest_complete,
                     self.ready_through, self._known)
        self._detect_silence()
        self.step_index += 1
        self._links = None

    def _open_slot(self, step: int) -> int:
        while self._held[step % len(self._steps)].any():
            self._grow()
        slot = step % len(self._steps)
        self._steps[slot] = step
        return slot

    def _exchange_bits(self, links: NDArray[np.intp]) -> None:
        first, second = links[:, 0], links[:, 1]
        if self.schedule.full_exchange:
            sizes = _bits.message_sizes(self._held, self._steps, MESSAGE_HEADER_BYTES,
                                        PACKET_HEADER_BYTES, ENTRY_BYTES)
            self.last_exchange_bytes = sizes[first] + sizes[second]
            self._held[:] = _flood(self._held, links, self.n)
            return
        self.last_exchange_bytes = _bits.exchange_pairs(
            self._held, self._steps, self._known, np.ascontiguousarray(first),
            np.ascontiguousarray(second), MESSAGE_HEADER_BYTES, PACKET_HEADER_BYTES,
            ENTRY_BYTES)

    def _exchange_payloads(self, links: NDArray[np.intp]) -> None:
        """Send each UAV's store as bytes; receivers learn only what they decode."""
        full = self.schedule.full_exchange
        messages = {(sender, receiver): self.message(sender, None if full else receiver)
                    for a, b in links.tolist() for sender, receiver in ((a, b), (b, a))}
        for a, b in links.tolist():
            for sender, receiver in ((a, b), (b, a)):
                _, packets = decode_message(messages[sender, receiver])
                for step, received in packets:
                    slot = step % len(self._steps)
                    uavs = received["uav"].astype(np.intp)
                    self._copies[slot, receiver, uavs] = received
                    np.bitwise_or.at(self._held[slot, receiver], self._own_word[uavs],
                                     self._own_bit[uavs])
        self.last_exchange_bytes = np.array(
            [len(messages[a, b]) + len(messages[b, a]) for a, b in links.tolist()],
            dtype=np.int64)

    def message(self, uav: int, to: int | None = None) -> bytes:
        """The encoded message UAV ``uav`` would send now: its live packets, oldest first
        (the newest complete one included, as in Yang et al., 2020, sec. IV); to UAV ``to``,
        what :func:`coopnav.comms._bits.sendable` gives: less the packets ``to`` has filtered
        as far as ``uav`` knows, and no entry of a UAV newer than a packet sent without it."""
        if to is None:
            return encode_message(uav, self._packets_of(uav, self._held[:, uav]))
        words = _bits.sendable(self._held, self._steps, uav, self._known[uav, to])
        return encode_message(uav, self._packets_of(uav, words))

    def _packets_of(self, uav: int, words: NDArray[np.uint64]) -> list[Packet]:
        """The packets ``(step, entries)`` of UAV ``uav``'s store that the bitmasks ``words``
        ``(window, words)`` mark, oldest first."""
        order = np.argsort(self._steps)
        return [(int(self._steps[slot]), self._masked(slot, uav, words[slot]))
                for slot in order if self._steps[slot] >= 0 and words[slot].any()]

    def _masked(self, slot: int, uav: int, words: NDArray[np.uint64]) -> NDArray[np.void]:
        """The entries of ``slot`` that the bitmask ``words`` marks, as UAV ``uav``'s store
        holds them: its decoded copies with payloads, else the measured records."""
        mask = self._bits(words)
        return self._copies[slot, uav, mask] if self.payloads else self._truth[slot, mask]

    def _read(self, slot: int, uav: int, words: NDArray[np.uint64]) -> NDArray[np.void]:
        """:meth:`_masked`, read-only, and read once a step for all the stores that hold the
        same entries."""
        key = (slot, uav if self.payloads else -1, words.tobytes())
        entries = self._reads.get(key)
        if entries is None:
            entries = self._masked(slot, uav, words)
            entries.flags.writeable = False
            self._reads[key] = entries
        return entries

    def _held_mask(self, slot: int, uav: int) -> NDArray[np.bool_]:
        return self._bits(self._held[slot, uav])

    def _bits(self, words: NDArray[np.uint64]) -> NDArray[np.bool_]:
        """Bitmasks ``(..., words)`` as booleans ``(..., n)``."""
        octets = words.astype("<u8", copy=False).view(np.uint8)
        return np.unpackbits(octets, axis=-1, count=self.n, bitorder="little").view(bool)

    def members(self, uav: int) -> NDArray[np.bool_]:
        """Shape ``(n,)``: the UAVs that UAV ``uav`` counts in the group."""
        return self._bits(self._expected[uav])

    def _detect_silence(self) -> None:
        """Leave out of each UAV's group the UAVs it has no news of from the last
        ``silence_timeout_steps`` steps (an entry of such a step, or a complete packet of one,
        which holds every UAV counted): from the step at which the first packet times out."""
        horizon = self.step_index - (self._timeout or 0)
        if self._timeout is None or horizon < 0:
            return
        silent = _bits.silent(self._held, self._steps, self._expected, self.newest_complete,
                              horizon, self._own_word, self._own_bit)
        if not silent.any():
            return
        self._expected &= ~silent
        self.declared_lost[self._bits(silent)] = self.step_index

    def lag(self) -> NDArray[np.int64]:
        """Per UAV, how far (steps) its filters are behind after the last step: the age of
        the newest packet of :attr:`ready_through`; -1 before the first."""
        last = self.step_index - 1
        return np.where(self.ready_through >= 0, last - self.ready_through, -1)

    def store(self, uav: int) -> PacketStore:
        """UAV ``uav``'s packet store (a live view)."""
        if not 0 <= uav < self.n:
            raise IndexError(f"UAV {uav} out of range 0..{self.n - 1}")
        return PacketStore(self, uav)


def _flood(held: NDArray[np.uint64], links: NDArray[np.intp], n: int) -> NDArray[np.uint64]:
    """One simultaneous all-to-all round: every UAV gets the stores of its linked UAVs."""
    if len(links) == n * (n - 1) // 2:
        return np.broadcast_to(np.bitwise_or.reduce(held, axis=1)[:, None], held.shape)
    linked = np.eye(n, dtype=bool)
    linked[links[:, 0], links[:, 1]] = True
    linked[links[:, 1], links[:, 0]] = True
    return np.stack([np.bitwise_or.reduce(held[:, linked[i]], axis=1) for i in range(n)],
                    axis=1)


class PacketStore:
    """One UAV's packets D_k: what the estimator on that UAV may use, and nothing more.

    A read-only view into a :class:`CommsNetwork`; it follows the network as it steps.
    """

    def __init__(self, network: CommsNetwork, uav: int) -> None:
        self.network = network
        self.uav = uav

    def steps(self) -> list[int]:
        """Steps k of the packets held (at least one entry), oldest first."""
        net = self.network
        held = net._held[:, self.uav].any(axis=1) & (net._steps >= 0)
        return sorted(int(k) for k in net._steps[held])

    def holds(self, step: int) -> NDArray[np.bool_]:
        """Shape ``(n,)``: which UAVs' entries of step ``step`` this store holds."""
        slot = self._slot(step)
        if slot is None:
            return np.zeros(self.network.n, dtype=bool)
        return self.network._held_mask(slot, self.uav)

    def entries(self, step: int) -> NDArray[np.void]:
        """The held entries of step ``step`` (:data:`ENTRY_DTYPE`, by UAV, read-only),
        possibly none.

        With ``payloads=True`` these are the UAV's decoded copies; otherwise the measured
        records, masked to what the UAV holds (the tests show the two agree).
        """
        slot = self._slot(step)
        if slot is None:
            return np.zeros(0, dtype=ENTRY_DTYPE)
        return self.network._read(slot, self.uav, self.network._held[slot, self.uav])

    def newest_complete(self) -> tuple[int, NDArray[np.void]] | None:
        """``(k, entries)`` of the newest complete packet, or ``None`` before the first."""
        k = int(self.network.newest_complete[self.uav])
        return None if k < 0 else (k, self.entries(k))

    def _slot(self, step: int) -> int | None:
        slot = step % len(self.network._steps)
        return slot if self.network._steps[slot] == step else None
