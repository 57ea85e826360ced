"""The particle state's layout: rows by name, the estimate from the weighted means."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopnav.estimation.state import CML_LAYOUT, StateLayout


def test_the_cml_layout_is_the_papers_state_with_the_angles_cos_and_sin():
    assert CML_LAYOUT.states == ("x", "y", "heading", "gamma")
    assert CML_LAYOUT.rows == ("x", "y", "cos_heading", "sin_heading", "cos_gamma",
                               "sin_gamma", "heading", "gamma")
    assert CML_LAYOUT.n_mean_rows == 6
    assert CML_LAYOUT.trig_rows("gamma") == slice(4, 6)


def test_an_added_state_gets_rows_and_its_mean():
    layout = StateLayout(linear=("x", "y", "offset"), angles=("heading",))
    assert layout.rows == ("x", "y", "offset", "cos_heading", "sin_heading", "heading")
    rng = np.random.default_rng(2)
    state = np.empty((layout.n_rows, 400))
    state[layout.state_rows(layout.states)] = [rng.normal(5.0, 1.0, 400),
                                               rng.normal(-3.0, 1.0, 400),
                                               rng.normal(30.0, 2.0, 400),
                                               rng.normal(math.pi, 0.1, 400)]
    layout.fill_trig(state)
    weights = rng.uniform(size=400)
    weights /= weights.sum()
    means = (state @ weights)[:layout.n_mean_rows]
    estimate = layout.estimate(means, layout.states)
    expected_heading = math.atan2(np.sin(state[5]) @ weights, np.cos(state[5]) @ weights)
    np.testing.assert_allclose(estimate[:3], state[:3] @ weights, rtol=1e-14)
    assert estimate[3] == pytest.approx(expected_heading, abs=1e-14)
    # Around pi the circular mean stays near pi, where a plain mean of wrapped angles would not.
    assert abs(abs(estimate[3]) - math.pi) < 0.05


def test_an_unknown_row_names_the_rows_there_are():
    with pytest.raises(ValueError, match=r"no row 'bias'.*x, y"):
        CML_LAYOUT.row("bias")
