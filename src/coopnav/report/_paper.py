"""A study's table against the paper's values: difference, ratio and the Monte Carlo error.

Each column ``q`` with a ``paper_q`` column beside it is compared row by row. The Monte Carlo
error of the difference is that of two independent means over trials (or two standard
deviations), from the spreads the table holds: ours over the row's ``trials``, the paper's
over its 200 trials per case. A difference more than twice that error is one the trials
cannot explain, so it needs a reason (the map, the settings the paper leaves open, tracked
against per-vehicle filters).
"""

from __future__ import annotations

import math

from coopnav.report._blocks import Block, Paragraph, Table, format_cell, format_value
from coopnav.report._scale import PAPER_TRIALS

#: Prefix of a study table's columns that hold the paper's values.
PAPER_PREFIX = "paper_"
#: Differences beyond this many standard errors are marked as beyond the Monte Carlo error.
ERROR_SIGMAS = 2.0

EXPLANATION = (
    "Ours against the paper's values (the table's paper_* columns), row by row. "
    f"{ERROR_SIGMAS:g} x MC error: {ERROR_SIGMAS:g} standard errors of the difference, from "
    "the spread over trials the table gives (a mean's column q has its spread in q's "
    "std column: std_m for mean_m, dr_std_m for dr_mean_m, measured_std_m for measured_m): "
    f"ours over the row's trials (its trials column, or trials_X for a column naming X) "
    f"and the paper's over its {PAPER_TRIALS} where it gives one "
    "(a standard deviation's own error taken as that of a normal sample); n/a where the "
    "table has no spread. beyond: whether the difference is larger, so that the trials "
    "alone do not explain it.")


def comparison_blocks(header: list[str], rows: list[list[str]]) -> list[Block]:
    """Each of our columns next to its ``paper_*`` column, with difference, ratio, the
    difference's Monte Carlo error and whether it lies beyond it."""
    names = [name.removeprefix(PAPER_PREFIX) for name in header
             if name.startswith(PAPER_PREFIX) and name.removeprefix(PAPER_PREFIX) in header]
    if not names:
        return [Paragraph("The table has no paper_* columns to compare with: the paper gives "
                          "no figures for it. What the paper says of it, if anything, is in "
                          "the table's note and columns.")]
    lines = []
    for row in rows:
        cells = dict(zip(header, row, strict=False))
        for name in names:
            lines.append([format_cell(row[0]), name, *_against(cells, name)])
    return [Paragraph(EXPLANATION),
            Table([header[0], "quantity", "ours", "paper", "ours - paper", "ours / paper",
                   f"{ERROR_SIGMAS:g} x MC error", "beyond"], lines)]


def spread_column(name: str) -> str:
    """The column holding the spread over trials of column ``name``: ``mean`` becomes
    ``std`` (``dr_mean_m``: ``dr_std_m``); a standard deviation is its own; otherwise
    ``_std`` goes before the unit (``measured_m``: ``measured_std_m``)."""
    if "std" in name.split("_"):
        return name
    if "mean" in name.split("_"):
        return "_".join("std" if part == "mean" else part for part in name.split("_"))
    stem, _, unit = name.rpartition("_")
    return f"{stem}_std_{unit}" if stem else f"{name}_std"


def trials_column(name: str, header: list[str]) -> str:
    """The column holding the trial count of column ``name``: ``trials_<part>`` for a part
    of the name that has one (``mean_305m_m``: ``trials_305m``), else ``trials``."""
    return next((f"trials_{part}" for part in name.split("_")
                 if f"trials_{part}" in header), "trials")


def standard_error(name: str, spread: float, trials: float) -> float:
    """Standard error over ``trials`` of column ``name``'s statistic: a mean's
    ``spread / sqrt(trials)``; a standard deviation's ``spread / sqrt(2 (trials - 1))``."""
    if "std" in name.split("_"):
        return spread / math.sqrt(2.0 * (trials - 1.0)) if trials > 1 else math.inf
    return spread / math.sqrt(trials)


def _against(cells: dict[str, str], name: str) -> list[str]:
    """Cells ours, paper, difference, ratio, MC error and beyond (n/a where undefined)."""
    ours, paper = _number(cells.get(name)), _number(cells.get(PAPER_PREFIX + name))
    if ours is None or paper is None:
        return [format_value(ours), format_value(paper), "n/a", "n/a", "n/a", "n/a"]
    ratio = format_value(ours / paper) if paper else "n/a"
    error = _difference_error(cells, name)
    if error is None:
        return [format_value(ours), format_value(paper), format_value(ours - paper), ratio,
                "n/a", "n/a"]
    beyond = "yes" if abs(ours - paper) > ERROR_SIGMAS * error else "no"
    return [format_value(ours), format_value(paper), format_value(ours - paper), ratio,
            format_value(ERROR_SIGMAS * error), beyond]


def _difference_error(cells: dict[str, str], name: str) -> float | None:
    """Standard error of ours - paper; None without our spread or trial count."""
    spread, trials = _number(cells.get(spread_column(name))), _number(cells.get(
        trials_column(name, list(cells))))
    if spread is None or trials is None or trials < 1:
        return None
    variance = standard_error(name, spread, trials) ** 2
    paper_spread = _number(cells.get(PAPER_PREFIX + spread_column(name)))
    if paper_spread is not None:
        variance += standard_error(name, paper_spread, PAPER_TRIALS) ** 2
    return math.sqrt(variance) if math.isfinite(variance) else None


def _number(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) else None
