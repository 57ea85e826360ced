"""The comparison with the paper: difference, ratio and the difference's Monte Carlo error,
against values computed here and against the rate at which equal distributions are
marked as beyond it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import t

from coopnav.report._blocks import Table
from coopnav.report._paper import comparison_blocks, margin, spread_column, trials_column

HEADER = ["n_uavs", "trials", "mean_m", "paper_mean_m", "std_m", "paper_std_m",
          "measured_m", "measured_std_m", "paper_measured_m"]


def _lines(header: list[str], rows: list[list[str]]) -> dict[tuple[str, str], list[str]]:
    table = comparison_blocks(header, rows)[-1]
    assert isinstance(table, Table)
    return {(line[0], line[1]): line[2:] for line in table.rows}


@pytest.mark.parametrize(("name", "spread"), [
    ("mean_m", "std_m"), ("dr_mean_m", "dr_std_m"), ("std_m", "std_m"),
    ("dr_std_m", "dr_std_m"), ("measured_m", "measured_std_m"), ("rmse", "rmse_std")])
def test_each_column_finds_its_spread(name, spread):
    assert spread_column(name) == spread


def test_a_column_naming_a_case_takes_that_case_s_trials():
    header = ["n_uavs", "trials_305m", "mean_305m_m", "std_305m_m", "paper_mean_305m_m",
              "trials_3050m", "mean_3050m_m"]
    assert trials_column("mean_305m_m", header) == "trials_305m"
    assert trials_column("mean_3050m_m", header) == "trials_3050m"
    assert trials_column("mean_m", header) == "trials"
    lines = _lines(header, [["4", "25", "12", "3", "10", "25", "30"]])
    assert float(lines["4", "mean_305m_m"][4]) == pytest.approx(t.ppf(0.975, 24) * 3 / 5,
                                                               rel=1e-5)


def _welch(terms: list[tuple[float, int]]) -> float:
    """95 % half-width from (variance, dof) terms, Welch-Satterthwaite, written out here."""
    variance = sum(v for v, _ in terms)
    dof = variance**2 / sum(v**2 / d for v, d in terms)
    return t.ppf(0.975, dof) * math.sqrt(variance)


def test_the_margin_is_student_s_and_welch_s():
    # One term: the t interval of a mean over 4 trials, as any textbook gives it.
    assert margin([(2.0**2 / 4, 3)]) == pytest.approx(3.182446 * 2.0 / 2, rel=1e-6)
    # Many degrees of freedom: the normal's 1.96.
    assert margin([(1.0, 10**7)]) == pytest.approx(1.959964, rel=1e-6)
    assert margin([(0.5, 9), (0.08, 199)]) == pytest.approx(_welch([(0.5, 9), (0.08, 199)]))
    assert margin([(1.0, 0)]) is None and margin([(math.inf, 5)]) is None
    assert margin([(0.0, 0), (0.0, 4)]) == 0.0


def test_the_error_is_that_of_two_independent_means_and_deviations():
    lines = _lines(HEADER, [["8", "50", "12", "10", "5", "4", "0.6", "0.1", "0.59"]])
    assert lines["8", "mean_m"][:4] == ["12", "10", "2", "1.2"]
    mean = _welch([(5**2 / 50, 49), (4**2 / 200, 199)])
    assert float(lines["8", "mean_m"][4]) == pytest.approx(mean, rel=1e-5)
    assert lines["8", "mean_m"][5] == "yes"
    deviation = _welch([(5**2 / (2 * 49), 49), (4**2 / (2 * 199), 199)])
    assert float(lines["8", "std_m"][4]) == pytest.approx(deviation, rel=1e-5)
    assert lines["8", "std_m"][5] == "no"
    # The paper gives no spread of its distance errors: ours alone.
    assert float(lines["8", "measured_m"][4]) == pytest.approx(
        t.ppf(0.975, 49) * 0.1 / math.sqrt(50), rel=1e-5)
    assert lines["8", "measured_m"][5] == "no"


def test_three_trials_give_the_wide_interval_they_should():
    """With 3 trials Welch's t quantile is above 4: a difference of 3 that 2 standard errors
    (2.4) would call beyond the trials is within them."""
    lines = _lines(HEADER[:6], [["8", "3", "13", "10", "2", "4"]])
    two_errors = 2 * math.sqrt(2**2 / 3 + 4**2 / 200)
    assert float(lines["8", "mean_m"][4]) == pytest.approx(
        _welch([(2**2 / 3, 2), (4**2 / 200, 199)]), rel=1e-5)
    assert float(lines["8", "mean_m"][4]) > 1.5 * two_errors and two_errors < 3
    assert lines["8", "mean_m"][5] == "no"


def test_without_a_spread_or_a_value_the_error_is_not_made_up():
    header = ["n_uavs", "trials", "mean_m", "paper_mean_m", "unmeasured_m",
              "paper_unmeasured_m"]
    lines = _lines(header, [["3", "10", "5", "6", "", ""], ["4", "", "5", "6", "1", "2"]])
    assert lines["3", "mean_m"][4:] == ["n/a", "n/a"]
    assert ("3", "unmeasured_m") not in lines  # neither side gives it
    assert lines["4", "unmeasured_m"][:4] == ["1", "2", "-1", "0.5"]
    assert lines["4", "mean_m"][4:] == ["n/a", "n/a"]


def test_equal_distributions_are_beyond_it_at_the_normal_rate():
    """Our n trials and the paper's 200 drawn from one distribution: the mean's difference
    lies beyond the 95 % margin in about 5 % of studies, and the deviation's in about as
    many."""
    rng = np.random.default_rng(7)
    studies, trials = 2000, 40
    rows = []
    for _ in range(studies):
        ours, paper = rng.normal(30.0, 15.0, trials), rng.normal(30.0, 15.0, 200)
        rows.append(["8", str(trials), *(repr(float(value)) for value in (
            ours.mean(), paper.mean(), ours.std(ddof=1), paper.std(ddof=1)))])
    table = comparison_blocks(HEADER[:6], rows)[-1]
    assert isinstance(table, Table)
    for quantity in ("mean_m", "std_m"):
        beyond = [line[-1] == "yes" for line in table.rows if line[1] == quantity]
        assert len(beyond) == studies
        assert 0.03 < np.mean(beyond) < 0.08, quantity


def test_a_table_without_paper_columns_says_so():
    blocks = comparison_blocks(["n_uavs", "mean_m"], [["1", "3"]])
    assert "no paper_* columns" in blocks[0].text
