"""Study figures: the empirical CDF against scipy's, box whiskers at min and max."""

from pathlib import Path

import numpy as np
from scipy import stats

from coopnav.experiments._figures import empirical_cdf, plot_boxes, plot_cdfs, save_png_svg


def test_empirical_cdf_matches_scipy() -> None:
    values = np.random.default_rng(4).lognormal(3.0, 0.7, 57)
    x, p = empirical_cdf(values)
    reference = stats.ecdf(values).cdf
    np.testing.assert_array_equal(x, np.sort(values))
    np.testing.assert_allclose(p, reference.evaluate(x), rtol=0, atol=1e-15)
    assert p[-1] == 1.0 and np.all(np.diff(p) > 0)


def test_box_whiskers_reach_min_and_max() -> None:
    rng = np.random.default_rng(5)
    a, b = rng.normal(10, 3, 40), rng.normal(20, 5, 40)
    fig = plot_boxes({"N = 1": {"x": a, "y": b}}, "m", "t")
    ends = {round(float(v), 9) for line in fig.axes[0].lines for v in line.get_ydata()}
    for values in (a, b):
        assert round(float(values.min()), 9) in ends and round(float(values.max()), 9) in ends
        median = round(float(np.median(values)), 9)
        assert median in ends


def test_save_png_svg_writes_both_and_the_baseline_is_in_the_legend(tmp_path: Path) -> None:
    fig = plot_cdfs({"a": np.arange(5.0), "b": np.arange(3.0)}, "m", "t", baseline="b")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["a, 5 trials", "b (baseline), 3 trials"]
    written = save_png_svg(fig, tmp_path, "cdf")
    assert [p.name for p in written] == ["cdf.png", "cdf.svg"]
    assert all(p.stat().st_size > 0 for p in written)
