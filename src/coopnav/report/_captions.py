"""One sentence under every figure of a report: what the figure shows."""

from __future__ import annotations

import tomllib
from pathlib import Path

from coopnav.report._read import CONFIG_FILE

#: Captions of the figures ``coopnav run`` writes, by file name; ``{uav}`` is the tracked UAV.
RUN_CAPTIONS = {
    "tracks.png": "Tracks of the UAVs over the magnetic anomaly map, zoomed on the group: "
                  "the true paths, the filter's estimates and dead reckoning.",
    "error.png": "Position error of UAV {uav} over time, log scale: the filter, dead "
                 "reckoning and the accuracy bound.",
    "distance_error.png": "Error of the inter-UAV distances in UAV {uav}'s EKF over time, "
                          "for the pairs it measured and the others.",
    "offsets.png": "UAV {uav}'s magnetometer offset over time: the filter's estimate "
                   "+/- 2 sigma against the truth.",
    "particles.png": "UAV {uav}'s particle cloud at a few times over the map, with its true "
                     "and estimated position.",
    "flight.gif": "Animation of the flight: UAV {uav}'s particle cloud and the group's true "
                  "and estimated positions over time.",
}
#: Captions of the figures of the studies, by the start of the file name.
STUDY_CAPTIONS = {
    "cdf_even": "Empirical CDF of the tracked UAV's flight-averaged position error over the "
                "trials, one curve per even group size N.",
    "cdf_odd": "Empirical CDF of the tracked UAV's flight-averaged position error over the "
               "trials, one curve per odd group size N.",
    "cdf": "Empirical CDF of the tracked UAV's flight-averaged position error over the "
           "trials, one curve per case (the baseline thick and black).",
    "boxes": "Box plots of the tracked UAV's flight-averaged position error per case: "
             "minimum, quartiles, median and maximum over the trials.",
    "error_bound_vs_n": "Mean position error of the tracked UAV and its accuracy bound "
                        "(PCRB) against the group size N, next to the paper's values.",
}


def figure_caption(path: Path) -> str:
    """What the figure in ``path`` shows, in one sentence (a generic one for unknown files)."""
    if path.name in RUN_CAPTIONS:
        return RUN_CAPTIONS[path.name].format(uav=_tracked_uav(path.parent))
    if path.stem in STUDY_CAPTIONS:
        return STUDY_CAPTIONS[path.stem]
    return f"The figure {path.name} found in the folder (not one coopnav names)."


def histogram_caption(trials: int) -> str:
    """The caption of a batch's histogram of the position error over ``trials`` trials."""
    return (f"Histogram of the tracked UAV's flight-averaged position error "
            f"(mean_position_error_m) over the {trials} trials that did not fail.")


def _tracked_uav(folder: Path) -> str:
    """The tracked UAV of the run in ``folder`` by its config (0, the default, without one)."""
    try:
        config = tomllib.loads((folder / CONFIG_FILE).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "0"
    return str(config.get("scenario", {}).get("tracked_uav", 0))
