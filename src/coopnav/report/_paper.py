"""A study's table against the paper's values: difference, ratio and the Monte Carlo error.

Each column ``q`` with a ``paper_q`` column beside it is compared row by row. The Monte Carlo
error of the difference is the half-width of its 95 % interval from the trials: Student's t
quantile (Welch's degrees of freedom) times the standard error of two independent means over
trials (or two standard deviations), from the spreads the table holds, ours over the row's
``trials`` and the paper's over its 200 trials per case. A difference beyond it is one the
trials cannot explain, so it needs a reason (the map, the settings the paper leaves open,
tracked against per-vehicle filters). With t rather than a fixed two, a handful of trials
gives the wide interval it should.
"""

from __future__ import annotations

import math

from coopnav.report._blocks import Block, Paragraph, Table, format_cell, format_value
from coopnav.report._scale import PAPER_TRIALS

#: Prefix of a study table's columns that hold the paper's values.
PAPER_PREFIX = "paper_"
#: Confidence of the interval whose half-width is the Monte Carlo error.
CONFIDENCE = 0.95
#: The Monte Carlo error's column title.
ERROR_COLUMN = f"{CONFIDENCE * 100:.0f} % MC error"

EXPLANATION = (
    "Ours against the paper's values (the table's paper_* columns), row by row. "
    f"{ERROR_COLUMN}: the half-width of the difference's {CONFIDENCE * 100:.0f} % interval "
    "from the "
    "trials, Student's t quantile (Welch's degrees of freedom) times its standard error, "
    "from the spread over trials the table gives (a mean's column q has its spread in q's "
    "std column: std_m for mean_m, dr_std_m for dr_mean_m, measured_std_m for measured_m): "
    "ours over the row's trials (its trials column, or trials_X for a column naming X) "
    f"and the paper's over its {PAPER_TRIALS} where it gives one "
    "(a standard deviation's own error taken as that of a normal sample); n/a where the "
    "table has no spread. beyond: whether the difference is larger, so that the trials "
    "alone do not explain it. A quantity neither gives is left out.")


def margin(terms: list[tuple[float, float]]) -> float | None:
    """Half-width of the :data:`CONFIDENCE` interval of a sum of independent estimates, each
    given as ``(its variance, its degrees of freedom)``: Student's t quantile at Welch's
    degrees of freedom times the square root of the summed variance; None where a term
    with a variance has no degree of freedom, or a variance is not finite."""
    from scipy.stats import t

    variance = sum(v for v, _ in terms)
    if not math.isfinite(variance) or any(dof <= 0 and v > 0 for v, dof in terms):
        return None
    if variance == 0.0:
        return 0.0
    dof = variance**2 / sum(v * v / dof for v, dof in terms if v > 0)
    return float(t.ppf(0.5 + CONFIDENCE / 2, dof)) * math.sqrt(variance)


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
            if _number(cells.get(name)) is None and _number(cells.get(PAPER_PREFIX + name)) is None:
                continue
            lines.append([format_cell(row[0]), name, *_against(cells, name)])
    return [Paragraph(EXPLANATION),
            Table([header[0], "quantity", "ours", "paper", "ours - paper", "ours / paper",
                   ERROR_COLUMN, "beyond"], lines)]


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


def standard_error(name: str, spread: float, trials: float) -> tuple[float, float]:
    """Variance and degrees of freedom over ``trials`` of column ``name``'s statistic: a
    mean's ``spread^2 / trials``; a standard deviation's ``spread^2 / (2 (trials - 1))``;
    both with ``trials - 1`` degrees of freedom."""
    if "std" in name.split("_"):
        variance = spread**2 / (2.0 * (trials - 1.0)) if trials > 1 else math.inf
        return variance, trials - 1.0
    return spread**2 / trials, trials - 1.0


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
    beyond = "yes" if abs(ours - paper) > error else "no"
    return [format_value(ours), format_value(paper), format_value(ours - paper), ratio,
            format_value(error), beyond]


def _difference_error(cells: dict[str, str], name: str) -> float | None:
    """The Monte Carlo error of ours - paper; None without our spread or trial count."""
    spread, trials = _number(cells.get(spread_column(name))), _number(cells.get(
        trials_column(name, list(cells))))
    if spread is None or trials is None or trials < 1:
        return None
    terms = [standard_error(name, spread, trials)]
    paper_spread = _number(cells.get(PAPER_PREFIX + spread_column(name)))
    if paper_spread is not None:
        terms.append(standard_error(name, paper_spread, PAPER_TRIALS))
    return margin(terms)


def _number(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) else None
