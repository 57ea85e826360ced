"""A filter flown by hand along four lanes: the flight of the particle filter's model tests."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from coopnav.estimation.particle import MagneticParticleFilter

SIGMA_V_MPS = 0.3
SIGMA_YAW_RATE_RPS = math.radians(0.005)
SIGMA_MAG_NT = 10.0
DT_S = 0.1
SPEED_MPS = 50.0
#: The four UAVs' positions relative to UAV 0: lanes 1 km apart.
REL = np.column_stack([np.zeros(4), 1000.0 * np.arange(4)])


def fly_lanes(field_map, pf: MagneticParticleFilter, truth, rng: np.random.Generator,
              flight_s: float, bias_v_mps: float = 0.0, bias_w_rps: float = 0.0
              ) -> Iterator[float]:
    """Fly ``pf`` with UAV 0 east from ``truth`` (moved in place) at :data:`SPEED_MPS`, its
    odometry biased by ``bias_v_mps`` and ``bias_w_rps``, every UAV's reading each 0.2 s;
    yield the error of the filter's position after each update."""
    for k in range(int(flight_s / (2 * DT_S))):
        speed = SPEED_MPS + bias_v_mps + rng.normal(0, SIGMA_V_MPS, 2)
        yaw_rate = bias_w_rps + rng.normal(0, SIGMA_YAW_RATE_RPS, 2)
        truth[0] += SPEED_MPS * 2 * DT_S
        positions = truth + REL
        readings = (field_map.interpolate(positions[:, 0], positions[:, 1])
                    + rng.normal(0, SIGMA_MAG_NT, 4))
        pf.predict(speed, yaw_rate, DT_S, SIGMA_V_MPS, SIGMA_YAW_RATE_RPS, 0.0)
        pf.update(REL, readings, np.full(4, SIGMA_MAG_NT), (k + 1) * 2 * DT_S)
        yield math.hypot(*(pf.estimate()[:2] - truth))
