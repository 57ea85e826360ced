"""Pairwise communication: matching schedules, packet stores, propagation and lag.

At every 5 Hz step each UAV talks to, and ranges with, one partner (Yang et al., 2020,
sec. III.A); a :class:`Schedule` cycles the matchings, :class:`CommsNetwork` steps the
packet stores D_k of all UAVs over it, and the lag is measured from that model.
"""

from coopnav.comms._builders import (
    SCHEDULE_NAMES,
    custom_schedule,
    full_schedule,
    gossip_lower_bound,
    hypercube_matchings,
    knodel_matchings,
    knodel_schedule,
    make_schedule,
    paper_bound,
    paper_matchings,
    paper_schedule,
)
from coopnav.comms._network import CommsNetwork, PacketStore, make_entries
from coopnav.comms._payload import (
    ENTRY_BYTES,
    ENTRY_DTYPE,
    MESSAGE_HEADER_BYTES,
    PACKET_HEADER_BYTES,
    decode_message,
    encode_message,
)
from coopnav.comms._propagation import (
    rounds_by_phase,
    rounds_by_uav,
    rounds_to_complete,
    worst_rounds,
)
from coopnav.comms._report import LagStatistics, schedule_report, simulate_lag
from coopnav.comms._schedule import IDLE, Matching, Pair, Schedule

__all__ = [
    "ENTRY_BYTES",
    "ENTRY_DTYPE",
    "IDLE",
    "MESSAGE_HEADER_BYTES",
    "PACKET_HEADER_BYTES",
    "SCHEDULE_NAMES",
    "CommsNetwork",
    "LagStatistics",
    "Matching",
    "PacketStore",
    "Pair",
    "Schedule",
    "custom_schedule",
    "decode_message",
    "encode_message",
    "full_schedule",
    "gossip_lower_bound",
    "hypercube_matchings",
    "knodel_matchings",
    "knodel_schedule",
    "make_entries",
    "make_schedule",
    "paper_bound",
    "paper_matchings",
    "paper_schedule",
    "rounds_by_phase",
    "rounds_by_uav",
    "rounds_to_complete",
    "schedule_report",
    "simulate_lag",
    "worst_rounds",
]
