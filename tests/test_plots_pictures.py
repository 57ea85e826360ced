"""Pictures: tracks zoomed on the group with an inset of the whole map and a legend, particle
panels with labelled axes and a legend, titles on every figure, and flight GIFs of well
under 1 MB per minute of flight."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from cli_helpers import run
from coopnav import plots
from coopnav.config import resolve_config
from coopnav.results import write_run
from coopnav.simulation import run_trial

pytestmark = pytest.mark.usefixtures("one_numba_thread")

SHORT = ["scenario.duration_s=30", "filter.particles=300", "scenario.n_uavs=3",
         "output.bound=false"]


@pytest.fixture(scope="module")
def record(nav_map):
    return run_trial(resolve_config(overrides=SHORT), 2, nav_map)


def _titles(figure) -> list[str]:
    texts = [ax.get_title() for ax in figure.axes]
    if figure._suptitle is not None:
        texts.append(figure._suptitle.get_text())
    return [text for text in texts if text]


def test_tracks_are_zoomed_on_the_group_with_a_whole_map_inset_and_a_legend(nav_map, record):
    truth, estimate, dr = record.truth, record.estimate, record.dead_reckoning
    figure = plots.plot_tracks(nav_map, truth, estimate, dr, "tracks")
    ax = figure.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xy_km = np.concatenate([poses[..., :2].reshape(-1, 2) for poses in (truth, estimate, dr)])
    xy_km = xy_km / 1e3
    margin_km = plots.TRACK_MARGIN_M / 1e3
    assert x0 <= xy_km[:, 0].min() - margin_km * 0.99 and x1 >= xy_km[:, 0].max() + margin_km * 0.99
    assert y0 <= xy_km[:, 1].min() - margin_km * 0.99 and y1 >= xy_km[:, 1].max() + margin_km * 0.99
    mx0, mx1, my0, my1 = (value / 1e3 for value in nav_map.extent_m)
    # Zoomed: a small part of the map, not the whole of it.
    assert (x1 - x0) * (y1 - y0) < 0.05 * (mx1 - mx0) * (my1 - my0)
    (inset,) = ax.child_axes
    assert inset.get_xlim() == pytest.approx((mx0, mx1))
    assert inset.get_ylim() == pytest.approx((my0, my1))
    assert inset.get_title()
    (legend,) = figure.legends
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels[:3] == ["true", "estimated", "dead reckoning"]
    assert labels[3:] == [f"UAV {uav}" for uav in range(truth.shape[1])]
    plots.plt.close(figure)


def test_a_large_groups_colours_get_one_legend_entry(nav_map, record):
    many = np.repeat(record.truth, 4, axis=1)[..., :2]
    figure = plots.plot_tracks(nav_map, many, many, many, "tracks")
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert len(labels) == 4 and "12 UAVs" in labels[3]
    plots.plt.close(figure)


def test_track_extent_holds_every_finite_position_with_a_margin():
    tracks = np.array([[[0.0, 0.0], [np.nan, np.nan]], [[10_000.0, 1_000.0], [5.0, 5.0]]])
    x0, x1, y0, y1 = plots.track_extent_m(tracks)
    assert x0 <= -plots.TRACK_MARGIN_M and x1 >= 10_000.0 + plots.TRACK_MARGIN_M
    assert y1 - y0 >= plots.TRACK_MIN_ASPECT * (x1 - x0) - 1e-6
    assert y0 < 0.0 and y1 > 1_000.0


def test_particle_panels_have_km_axes_and_a_legend(nav_map, record):
    figure = plots.plot_particle_snapshots(nav_map, record.snapshots, 0, "clouds")
    panels = [ax for ax in figure.axes if ax.get_xlabel()]
    assert len(panels) == len(record.snapshots)
    for ax, snap in zip(panels, record.snapshots, strict=True):
        assert ax.get_xlabel() == "x east (km)"
        lo, hi = ax.get_xlim()
        assert lo < snap.truth_xy_m[0, 0] / 1e3 < hi  # km, about the true position
        assert ax.get_title().startswith("t = ")
    assert panels[0].get_ylabel() == "y north (km)"
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert any("particles" in label for label in labels)
    assert any("true" in label for label in labels) and any("estimate" in label
                                                          for label in labels)
    plots.plt.close(figure)


def test_every_figure_of_a_run_has_a_title_and_the_error_plot_a_log_scale(nav_map, record,
                                                                          tmp_path,
                                                                          monkeypatch):
    figures = {}

    def keep(figure, path):
        figures[path.name] = (_titles(figure), figure.axes[0].get_yscale())
        plots.plt.close(figure)
        return path

    monkeypatch.setattr(plots, "save_figure", keep)
    write_run(record, {}, nav_map, tmp_path)
    assert set(figures) == {"tracks.png", "error.png", "distance_error.png", "particles.png"}
    for name, (titles, _) in figures.items():
        assert titles, f"{name} has no title"
        assert any(len(title) > 20 for title in titles), (name, titles)
    assert figures["error.png"][1] == "log"


def test_animation_frames_are_few_per_minute():
    snapshots = [plots_snapshot(t) for t in np.linspace(0.0, 600.0, 200)]
    frames = plots.animation_frames(snapshots)
    assert frames[0] == 0 and frames[-1] == len(snapshots) - 1
    assert len(frames) == plots.ANIMATION_FRAMES_PER_MINUTE * 10
    assert plots.animation_frames(snapshots[:5]) == [0, 1, 2, 3, 4]


def plots_snapshot(time_s):
    from coopnav.simulation import Snapshot

    return Snapshot(time_s, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))


def test_the_gif_of_a_one_minute_demo_is_under_1_mb(tmp_path):
    out = tmp_path / "demo"
    result = run("run", "--animate", "--seed", "1", "--set", "scenario.duration_s=60",
                 "--set", "filter.particles=300", "--set", "output.plots=false",
                 "--set", "output.timeseries=false", "--out", out)
    assert result.exit_code == 0, result.output
    gif = out / "flight.gif"
    assert gif.stat().st_size < 1_000_000  # per minute of flight: this flight is one
    with Image.open(gif) as image:
        assert image.format == "GIF"
        assert 2 <= image.n_frames <= plots.ANIMATION_MIN_FRAMES
