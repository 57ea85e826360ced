"""Study figures: the empirical CDF against scipy's, box whiskers at min and max, the error and
the bound against N."""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from coopnav.experiments._figures import (
    empirical_cdf,
    plot_boxes,
    plot_cdfs,
    plot_error_bound_vs_n,
    save_png_svg,
    write_error_bound_vs_n,
)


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
    ends = {round(float(v), 9) for line in fig.axes[0].lines
            for v in np.asarray(line.get_ydata(), dtype=float)}
    for values in (a, b):
        assert round(float(values.min()), 9) in ends and round(float(values.max()), 9) in ends
        median = round(float(np.median(values)), 9)
        assert median in ends


def test_save_png_svg_writes_both_and_the_baseline_is_in_the_legend(tmp_path: Path) -> None:
    fig = plot_cdfs({"a": np.arange(5.0), "b": np.arange(3.0)}, "m", "t", baseline="b")
    labels = _legend(fig)
    assert labels == ["a, 5 trials", "b (baseline), 3 trials"]
    written = save_png_svg(fig, tmp_path, "cdf")
    assert [p.name for p in written] == ["cdf.png", "cdf.svg"]
    assert all(p.stat().st_size > 0 for p in written)


def test_the_same_figure_gives_the_same_bytes(tmp_path: Path) -> None:
    """No date and no random SVG ids: a committed figure changes only with what it shows."""
    def draw(folder: Path) -> list[bytes]:
        folder.mkdir()
        fig = plot_cdfs({"a": np.arange(5.0), "b": np.arange(3.0)}, "m", "t", baseline="b")
        return [path.read_bytes() for path in save_png_svg(fig, folder, "cdf")]

    first, second = draw(tmp_path / "one"), draw(tmp_path / "two")
    assert first == second
    assert b"<dc:date>" not in first[1]
    fig = plot_cdfs({"a": np.arange(6.0)}, "m", "t")
    assert save_png_svg(fig, tmp_path, "cdf")[1].read_bytes() != first[1]


def _summary(**metrics: dict[str, float | None]) -> dict[str, object]:
    """A ``summary.json`` of the given metric statistics."""
    return {"trials_done": 3, "trials_failed": 0, "metrics": metrics}


def _error(mean: float | None, p5: float | None, p95: float | None
           ) -> dict[str, float | None]:
    return {"mean": mean, "p5": p5, "p95": p95}


def _lines(fig: Figure) -> dict[str, tuple[list[float], list[float]]]:
    """The labelled lines of ``fig``'s axes: label to (x, y)."""
    return {str(line.get_label()): (np.asarray(line.get_xdata(), dtype=float).tolist(),
                                    np.asarray(line.get_ydata(), dtype=float).tolist())
            for line in fig.axes[0].lines if not str(line.get_label()).startswith("_")}


def _legend(fig: Figure) -> list[str]:
    legend = fig.axes[0].get_legend()
    assert legend is not None
    return [text.get_text() for text in legend.get_texts()]


#: The legend labels of the error, the paper's means and the bound.
ERROR_LABEL = "coopnav: mean over trials, bar p5 to p95"
PAPER_LABEL = "paper: mean over trials"
BOUND_LABEL = "bound (posterior Cramer-Rao): mean over trials"


def test_error_bound_vs_n_draws_the_means_the_bars_the_paper_and_the_bound(
        tmp_path: Path) -> None:
    summaries = {
        3: _summary(mean_position_error_m=_error(50.0, 30.0, 80.0),
                    crlb_drms_m={"mean": 12.0}),
        1: _summary(mean_position_error_m=_error(60.0, 35.0, 95.0),
                    crlb_drms_m={"mean": 25.0}),
        # A size flown before the bound: its error is drawn, not its bound.
        8: _summary(mean_position_error_m=_error(30.0, 20.0, 45.0)),
    }
    paper = {1: 59.4, 3: 52.3, 8: 30.3, 16: 20.2}
    fig = plot_error_bound_vs_n(summaries, paper, "t")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and ax.get_title() == "t"
    assert "(m)" in ax.get_ylabel() and "N" in ax.get_xlabel()
    assert list(ax.get_xticks()) == [1, 3, 8]
    lines = _lines(fig)
    assert lines[ERROR_LABEL] == ([1, 3, 8], [60.0, 50.0, 30.0])
    # The paper's values at the sizes shown only.
    assert lines[PAPER_LABEL] == ([1, 3, 8], [59.4, 52.3, 30.3])
    assert lines[BOUND_LABEL] == ([1, 3], [25.0, 12.0])
    bars = {(tuple(np.asarray(line.get_xdata(), dtype=float).tolist()),
             tuple(np.asarray(line.get_ydata(), dtype=float).tolist()))
            for line in ax.lines if str(line.get_label()).startswith("_")}
    assert bars == {((1, 1), (35.0, 95.0)), ((3, 3), (30.0, 80.0)), ((8, 8), (20.0, 45.0))}
    assert _legend(fig) == [ERROR_LABEL, PAPER_LABEL, BOUND_LABEL]
    written = save_png_svg(fig, tmp_path, "error_bound_vs_n")
    assert [p.name for p in written] == ["error_bound_vs_n.png", "error_bound_vs_n.svg"]


def test_error_bound_vs_n_without_any_bound_has_no_bound_line(tmp_path: Path) -> None:
    summaries = {1: _summary(mean_position_error_m=_error(60.0, 35.0, 95.0),
                             crlb_drms_m={"mean": None}),
                 4: _summary(mean_position_error_m=_error(45.0, 30.0, 70.0))}
    fig = plot_error_bound_vs_n(summaries, {1: 59.4, 4: 47.8}, "t")
    assert _legend(fig) == [ERROR_LABEL, PAPER_LABEL]
    assert _lines(fig)[ERROR_LABEL] == ([1, 4], [60.0, 45.0])
    written = write_error_bound_vs_n(summaries, {1: 59.4, 4: 47.8}, tmp_path, "e", "t")
    assert [p.name for p in written] == ["e.png", "e.svg"]
    assert all(p.stat().st_size > 0 for p in written)
    # No size with an error: nothing written.
    empty = {1: _summary(mean_position_error_m=_error(None, None, None))}
    assert write_error_bound_vs_n(empty, {1: 59.4}, tmp_path, "none", "t") == []
    assert not (tmp_path / "none.png").exists()
