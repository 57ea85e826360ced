"""Whether a study ran at the paper's scale, and the caveat its report shows where not.

The paper's studies fly 1 h (3600 s) with 10 000 particles per filter, 200 trials per case
and one filter per vehicle (``filter.mode = per-vehicle``); a smaller run shows the trends,
not the paper's values.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coopnav.report._read import CONFIG_FILE, STUDY_FILE, held_trials, read_json

PAPER_DURATION_S = 3600.0
PAPER_PARTICLES = 10_000
PAPER_TRIALS = 200
PAPER_MODE = "per-vehicle"


@dataclass(frozen=True)
class Scale:
    """How a study ran; None where the folder does not tell (taken as the paper's)."""

    duration_s: float | None
    particles: int | None
    trials: int | None
    mode: str | None
    #: The fewest trials any case holds, where that is fewer than ``trials`` (the most).
    fewest_trials: int | None = None


def study_scale(folder: Path) -> Scale:
    """The scale of the study in ``folder``: a case's ``config.toml`` (what was flown), else
    ``study.json`` (its options; null there is the paper's value); the trials the cases
    hold (the most and the fewest of any case), else ``study.json``'s ``trials``."""
    study = read_json(folder / STUDY_FILE)
    labels = [str(label) for label in study.get("cases", [])]
    config = next((c for c in map(_case_config, (folder / label for label in labels))
                   if c is not None), {})
    scenario, filters = config.get("scenario", {}), config.get("filter", {})
    counts = [c for c in (held_trials(folder / label) for label in labels) if c is not None]
    return Scale(
        duration_s=_number(scenario.get("duration_s", study.get("duration_s"))),
        particles=_integer(filters.get("particles", study.get("particles"))),
        trials=max(counts) if counts else _integer(study.get("trials")),
        mode=_text(filters.get("mode", _override(study, "filter.mode"))),
        fewest_trials=min(counts) if counts and min(counts) < max(counts) else None)


def scale_caveat(scale: Scale) -> str | None:
    """The line a comparison with the paper carries when ``scale`` is not the paper's."""
    differences = []
    if scale.duration_s is not None and scale.duration_s != PAPER_DURATION_S:
        differences.append(f"{scale.duration_s:g} s flights (paper {PAPER_DURATION_S:g} s)")
    if scale.particles is not None and scale.particles != PAPER_PARTICLES:
        differences.append(f"{scale.particles:,} particles (paper {PAPER_PARTICLES:,})")
    fewest = scale.trials if scale.fewest_trials is None else scale.fewest_trials
    if scale.trials is not None and (scale.trials, fewest) != (PAPER_TRIALS, PAPER_TRIALS):
        held = f"{scale.trials:,}" if fewest == scale.trials else f"{fewest:,}-{scale.trials:,}"
        differences.append(f"{held} trials (paper {PAPER_TRIALS:,})")
    if scale.mode is not None and scale.mode != PAPER_MODE:
        differences.append(f"{scale.mode} mode (paper {PAPER_MODE})")
    if not differences:
        return None
    return (f"Scale differs from the paper's: {', '.join(differences)}: compare the trends, "
            "not the values.")


def _case_config(case: Path) -> dict[str, Any] | None:
    try:
        return tomllib.loads((case / CONFIG_FILE).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


def _override(study: dict[str, Any], key: str) -> Any:
    """The value ``study.json``'s overrides give ``key`` (the last one), None if none does."""
    value = None
    for override in study.get("overrides", []) or []:
        name, _, text = str(override).partition("=")
        if name.strip() == key:
            try:
                value = tomllib.loads(f"v = {text}")["v"]
            except tomllib.TOMLDecodeError:
                value = text.strip()
    return value


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) else None


def _integer(value: Any) -> int | None:
    return int(value) if isinstance(value, int | float) else None


def _text(value: Any) -> str | None:
    return value if isinstance(value, str) else None
