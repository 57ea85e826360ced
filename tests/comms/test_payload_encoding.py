"""The radio message: decoding gives back every entry bit for bit, sizes as counted."""

from __future__ import annotations

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given

from coopnav.comms import (
    ENTRY_BYTES,
    ENTRY_DTYPE,
    MESSAGE_HEADER_BYTES,
    PACKET_HEADER_BYTES,
    decode_message,
    encode_message,
)

floats32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


@st.composite
def packets(draw: st.DrawFn) -> list[tuple[int, np.ndarray]]:
    steps = draw(st.lists(st.integers(0, 2**32 - 1), max_size=6, unique=True))
    out = []
    for step in steps:
        uavs = draw(st.lists(st.integers(0, 200), max_size=12, unique=True))
        entries = np.zeros(len(uavs), dtype=ENTRY_DTYPE)
        entries["uav"] = uavs
        entries["partner"] = draw(st.lists(st.integers(-1, 200), min_size=len(uavs),
                                           max_size=len(uavs)))
        for name in ("speed_mps", "yaw_rate_rps", "range_m", "magnetic_nt"):
            entries[name] = draw(st.lists(floats32, min_size=len(uavs), max_size=len(uavs)))
        out.append((step, entries))
    return out


@given(sender=st.integers(0, 2**16 - 1), sent=packets())
def test_decoding_returns_what_was_encoded(sender, sent):
    data = encode_message(sender, sent)
    got_sender, got = decode_message(data)
    assert got_sender == sender
    nonempty = [(k, e) for k, e in sent if len(e)]
    assert [k for k, _ in got] == [k for k, _ in nonempty]
    for (_, ours), (_, theirs) in zip(nonempty, got, strict=True):
        assert theirs.dtype == ENTRY_DTYPE
        assert theirs.tobytes() == ours.tobytes()


@given(sent=packets())
def test_counted_size_is_the_encoded_length(sent):
    counts = np.array([len(e) for _, e in sent] or [0])
    assert len(encode_message(0, sent)) == (MESSAGE_HEADER_BYTES + PACKET_HEADER_BYTES
                                            * sum(c > 0 for c in counts)
                                            + ENTRY_BYTES * counts.sum())


def test_a_truncated_message_is_refused():
    entries = np.zeros(3, dtype=ENTRY_DTYPE)
    data = encode_message(1, [(5, entries)])
    with pytest.raises(ValueError):
        decode_message(data[:-1])
    with pytest.raises(ValueError, match="holds"):
        decode_message(data + b"\0")
