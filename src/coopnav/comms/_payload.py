"""The binary radio message: a UAV's packet store as little-endian records.

A message is a header (sender, number of packets), then per packet D_k a header (step k,
number of entries) followed by its entries d_k^(j). Each entry is what UAV j measured at
step k (Yang et al., 2020, sec. IV: speed, yaw rate, range with its partner, magnetic
reading), in float32: 20 bytes an entry, 6 a packet, 4 a message.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

ENTRY_DTYPE = np.dtype([
    ("uav", "<u2"),
    ("partner", "<i2"),
    ("speed_mps", "<f4"),
    ("yaw_rate_rps", "<f4"),
    ("range_m", "<f4"),
    ("magnetic_nt", "<f4"),
    ("lag", "u1"),
])
"""One entry d_k^(j): the measuring UAV, its ranging partner (-1: none), speed (m/s), yaw
rate (rad/s), range to the partner (m, NaN without one), magnetic anomaly (nT), and ``k`` less
the newest step through which UAV j had filtered every packet (:data:`MAX_LAG` for that many
or more, or none yet)."""

#: The largest lag an entry can carry; a longer one is sent as this (an older step: safe).
MAX_LAG = 255

PACKET_HEADER_DTYPE = np.dtype([("step", "<u4"), ("count", "<u2")])
MESSAGE_HEADER_DTYPE = np.dtype([("sender", "<u2"), ("packets", "<u2")])

ENTRY_BYTES = ENTRY_DTYPE.itemsize
PACKET_HEADER_BYTES = PACKET_HEADER_DTYPE.itemsize
MESSAGE_HEADER_BYTES = MESSAGE_HEADER_DTYPE.itemsize

Packet = tuple[int, NDArray[np.void]]


def encode_message(sender: int, packets: Sequence[Packet]) -> bytes:
    """Encode ``(step, entries)`` packets sent by UAV ``sender``.

    Parameters
    ----------
    sender
        The sending UAV, 0 .. 65535.
    packets
        Pairs of a step index (0 .. 2^32 - 1) and an :data:`ENTRY_DTYPE` array; packets with
        no entries are left out.
    """
    sent = [(step, entries) for step, entries in packets if len(entries)]
    header = np.array([(sender, len(sent))], dtype=MESSAGE_HEADER_DTYPE)
    chunks = [header.tobytes()]
    for step, entries in sent:
        chunks.append(np.array([(step, len(entries))], dtype=PACKET_HEADER_DTYPE).tobytes())
        chunks.append(np.ascontiguousarray(entries, dtype=ENTRY_DTYPE).tobytes())
    return b"".join(chunks)


def decode_message(data: bytes) -> tuple[int, list[Packet]]:
    """Decode :func:`encode_message`'s bytes into ``(sender, [(step, entries), ...])``."""
    header = np.frombuffer(data, dtype=MESSAGE_HEADER_DTYPE, count=1)[0]
    offset = MESSAGE_HEADER_BYTES
    packets: list[Packet] = []
    for _ in range(int(header["packets"])):
        packet = np.frombuffer(data, dtype=PACKET_HEADER_DTYPE, count=1, offset=offset)[0]
        offset += PACKET_HEADER_BYTES
        count = int(packet["count"])
        entries = np.frombuffer(data, dtype=ENTRY_DTYPE, count=count, offset=offset).copy()
        offset += count * ENTRY_BYTES
        packets.append((int(packet["step"]), entries))
    if offset != len(data):
        raise ValueError(f"message of {len(data)} bytes holds {offset} bytes of packets")
    return int(header["sender"]), packets
