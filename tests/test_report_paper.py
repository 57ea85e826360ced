"""The comparison with the paper: difference, ratio and the difference's Monte Carlo error,
against values computed here and against the rate at which equal distributions are
marked as beyond it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopnav.report._blocks import Table
from coopnav.report._paper import comparison_blocks, spread_column, trials_column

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
    assert float(lines["4", "mean_305m_m"][4]) == pytest.approx(2 * 3 / 5, rel=1e-5)


def test_the_error_is_that_of_two_independent_means_and_deviations():
    lines = _lines(HEADER, [["8", "50", "12", "10", "5", "4", "0.6", "0.1", "0.59"]])
    mean = 2 * math.sqrt(5**2 / 50 + 4**2 / 200)
    assert lines["8", "mean_m"][:4] == ["12", "10", "2", "1.2"]
    assert float(lines["8", "mean_m"][4]) == pytest.approx(mean, rel=1e-5)
    assert lines["8", "mean_m"][5] == "yes"
    deviation = 2 * math.sqrt(5**2 / (2 * 49) + 4**2 / (2 * 199))
    assert float(lines["8", "std_m"][4]) == pytest.approx(deviation, rel=1e-5)
    assert lines["8", "std_m"][5] == "no"
    # The paper gives no spread of its distance errors: ours alone.
    assert float(lines["8", "measured_m"][4]) == pytest.approx(2 * 0.1 / math.sqrt(50),
                                                               rel=1e-5)
    assert lines["8", "measured_m"][5] == "no"


def test_without_a_spread_or_a_value_the_error_is_not_made_up():
    header = ["n_uavs", "trials", "mean_m", "paper_mean_m", "unmeasured_m",
              "paper_unmeasured_m"]
    lines = _lines(header, [["3", "10", "5", "6", "", ""], ["4", "", "5", "6", "1", "2"]])
    assert lines["3", "mean_m"][4:] == ["n/a", "n/a"]
    assert lines["3", "unmeasured_m"] == ["n/a"] * 6
    assert lines["4", "mean_m"][4:] == ["n/a", "n/a"]


def test_equal_distributions_are_beyond_it_at_the_normal_rate():
    """Our n trials and the paper's 200 drawn from one distribution: the mean's difference
    lies beyond 2 standard errors in about 4.6 % of studies (a little more with the
    spreads estimated), and the deviation's in about as many."""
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
