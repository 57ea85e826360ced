"""Short trials whose numbers a refactor must keep: the cases, and their saved results.

``python tests/estimation/regression_cases.py`` rewrites ``data/regression_trials.npz`` from
the code as it is; do that only for a change meant to alter the numbers, and say so in the
commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coopnav.config import resolve_config
from coopnav.maps import synthetic_map
from coopnav.simulation import TrialRecord, run_trial

SAVED = Path(__file__).parent / "data" / "regression_trials.npz"
#: The record's arrays compared: every UAV's estimate, the filters' own outputs, the CRL
#: positions and the particle filters' ESS.
ARRAYS = ("estimate", "filter_estimate", "crl_xy_m", "ess")
#: The particle filter of the paper and of the defaults (no bias states, ten times the
#: odometry's noise), named: the cases saved before the bias states came keep it.
PAPER_PF = ["filter.odometry_biases=none", "filter.process_noise_scale=10",
            "filter.wide_noise_share=0"]
#: name: (seed, overrides); 1-2 minutes of flight at a few hundred particles.
CASES: dict[str, tuple[int, list[str]]] = {
    "tracked-4": (1, ["scenario.n_uavs=4", "scenario.duration_s=60", "filter.particles=400",
                      "filter.mode=tracked", *PAPER_PF]),
    "per-vehicle-3-student-t": (2, ["scenario.n_uavs=3", "scenario.duration_s=40",
                                    "filter.particles=300", "filter.mode=per-vehicle",
                                    "filter.likelihood=student-t",
                                    "comms.loss_probability=0.2", *PAPER_PF]),
    "lone": (3, ["scenario.n_uavs=1", "scenario.duration_s=60", "filter.particles=400",
                 *PAPER_PF]),
    "tracked-5-authors-ekf-walk": (4, ["scenario.n_uavs=5", "scenario.duration_s=60",
                                       "filter.particles=300", "filter.mode=tracked",
                                       "filter.ekf_noise=authors", "filter.gamma_walk=ekf",
                                       "filter.jitter_m=1.0", *PAPER_PF]),
    "tracked-4-biases": (5, ["scenario.n_uavs=4", "scenario.duration_s=60",
                             "filter.particles=400", "filter.mode=tracked",
                             "filter.odometry_biases=estimated",
                             "filter.process_noise_scale=2", "filter.wide_noise_share=0"]),
    "tracked-4-defaults": (5, ["scenario.n_uavs=4", "scenario.duration_s=60",
                               "filter.particles=400", "filter.mode=tracked"]),
}


def regression_map():
    """The 40 x 14 km synthetic map of the estimator tests."""
    return synthetic_map(seed=5, width_km=40.0, height_km=14.0, spacing_m=200.0, cache=False)


def fly(name: str, navigation_map, *extra: str) -> TrialRecord:
    """Case ``name``'s trial, with ``extra`` overrides after its own."""
    seed, overrides = CASES[name]
    return run_trial(resolve_config(overrides=[*overrides, *extra]), seed, navigation_map)


def save() -> None:
    navigation_map = regression_map()
    arrays = {}
    for name in CASES:
        record = fly(name, navigation_map)
        arrays.update({f"{name}/{key}": getattr(record, key) for key in ARRAYS})
    SAVED.parent.mkdir(exist_ok=True)
    np.savez_compressed(SAVED, **arrays)


if __name__ == "__main__":
    save()
