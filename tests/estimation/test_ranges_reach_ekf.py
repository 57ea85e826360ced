"""Every range taken reaches the tracked UAV's EKF exactly once, whatever the group's parity,
schedule and link losses; only those of a UAV lost, or taken for lost and dropped from the
EKF (silent for the timeout), may not.

A packet times out missing UAV x's entry exactly when x is taken for lost: stores forget no
packet before every UAV has filtered it (those they have left out of their group too), and pass
on no entry of x newer than a packet they send without x's, so x's entry of a step reaches a
store no later than any newer entry of x, and a store with no entry of x as new as the
timed-out packet has had no news of x for the timeout (:class:`coopnav.comms.CommsNetwork`)."""

from __future__ import annotations

import hypothesis.strategies as st
import numpy as np
from hypothesis import example, given, settings

from coopnav.config import resolve_config
from coopnav.metrics import range_counts, summarize
from coopnav.simulation import run_trial

DURATION_S = 40.0


def taken_by_pair(record, last_step: int) -> np.ndarray:
    """``(N, N)``: the ranges the radios took of each pair i < j through ``last_step``."""
    n = record.partner.shape[1]
    counts = np.zeros((n, n), dtype=np.int64)
    partner, ranges = record.partner[:last_step + 1], record.range_m[:last_step + 1]
    rows, uavs = np.nonzero((partner > np.arange(n)) & np.isfinite(ranges))
    np.add.at(counts, (uavs, partner[rows, uavs]), 1)
    return counts


@st.composite
def scenarios(draw: st.DrawFn) -> tuple[list[str], int | None]:
    """Random groups, schedules, link losses and outages, and at times a UAV lost."""
    n = draw(st.integers(2, 9))
    overrides = [f"scenario.n_uavs={n}", f"scenario.duration_s={DURATION_S}",
                 "filter.particles=20", "trajectory.start_margin_m=2000",
                 f"filter.mode={draw(st.sampled_from(['tracked', 'per-vehicle']))}",
                 f"comms.schedule={draw(st.sampled_from(['paper', 'knodel', 'full']))}",
                 f"comms.loss_probability={draw(st.sampled_from([0.0, 0.1, 0.4, 0.7]))}",
                 f"comms.silence_timeout_s={draw(st.sampled_from([2.0, 10.0]))}"]
    if n > 2 and draw(st.booleans()):
        start = draw(st.floats(0.0, DURATION_S / 2))
        overrides.append(f"faults.link_outages=[{{uavs=[0, {n - 1}], start_s={start}, "
                         f"end_s={start + draw(st.floats(0.5, 5.0))}}}]")
    lost = None
    if n > 2 and draw(st.booleans()):
        lost = draw(st.integers(1, n - 1))
        overrides.append(f"faults.uav_loss=[{{uav={lost}, time_s="
                         f"{draw(st.floats(0.0, DURATION_S))}}}]")
    return overrides, lost


#: UAVs 2 and 3 leave the others out for silence while UAV 0 still counts them: their stores
#: once forgot a packet as soon as 2 and 3 had filtered it, before 0 had their entries of it,
#: and their newer entries then reached 0, so the packet timed out there without their range.
FORGOTTEN_FOR_A_UAV_LEFT_OUT = (
    ["scenario.n_uavs=6", f"scenario.duration_s={DURATION_S}", "filter.particles=20",
     "trajectory.start_margin_m=2000", "filter.mode=tracked", "comms.schedule=knodel",
     "comms.loss_probability=0.4", "comms.silence_timeout_s=2.0",
     "faults.uav_loss=[{uav=4, time_s=0.0}]"], 4)


@settings(max_examples=25, deadline=None)
@given(scenario=scenarios(), seed=st.integers(0, 2**16))
@example(scenario=FORGOTTEN_FOR_A_UAV_LEFT_OUT, seed=3414)
def test_every_range_reaches_the_tracked_ekf_exactly_once(small_map, scenario, seed):
    overrides, lost = scenario
    record = run_trial(resolve_config(overrides=overrides), seed, small_map)
    last = int(record.filter_radio_step[-1, record.config.scenario.tracked_uav])
    taken = taken_by_pair(record, last)
    used = record.ranges_by_pair
    assert used is not None
    out = np.isnan(record.crl_xy_m[-1, :, 0])
    if lost is not None:
        out[lost] = True
    involved = out[:, None] | out[None, :]
    np.testing.assert_array_equal(used[~involved], taken[~involved])
    assert (used[involved] <= taken[involved]).all()
    used_total, lost_total = range_counts(record)
    assert used_total == used.sum() and lost_total == taken.sum() - used.sum()
    assert summarize(record)["ranges_lost"] == lost_total
    if not out.any():
        assert lost_total == 0
