"""Figures: maps with tracks, particle clouds, error curves, offsets and the flight GIF."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from numpy.typing import NDArray

from coopnav.atomic import write_atomic

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.image import AxesImage

    from coopnav.maps import MagneticMap
    from coopnav.simulation import Snapshot

#: Longest map name shown in a title; synthetic maps carry their whole parameter list.
TITLE_CHARS = 60
#: Panels of the particle-snapshot figure, and the smallest half-width of a panel, m.
SNAPSHOT_PANELS = 6
CLOUD_MIN_HALF_WIDTH_M = 50.0
#: Margin of the tracks figure around the flown tracks: a fraction of their span, at least
#: TRACK_MARGIN_M; its height at least TRACK_MIN_ASPECT of its width (room for the inset).
TRACK_MARGIN_FRACTION = 0.08
TRACK_MARGIN_M = 300.0
TRACK_MIN_ASPECT = 0.35
#: Width and height of the whole-map inset, as fractions of the tracks axes.
INSET_FRACTION = 0.3
#: Most UAVs named one by one in a legend; a larger group's colours get one entry.
LEGEND_UAVS = 10
#: Most frames of the flight GIF per minute of flight (and at least ANIMATION_MIN_FRAMES),
#: its size (inches) and resolution, and the colour levels of its map: a GIF's palette holds
#: 256 colours, and flat areas of few colours compress well.
ANIMATION_FRAMES_PER_MINUTE = 10
ANIMATION_MIN_FRAMES = 12
ANIMATION_SIZE_IN = (8.0, 3.4)
ANIMATION_DPI = 90
ANIMATION_MAP_LEVELS = 12
#: Most panels of the offsets figure (one per UAV); a larger group shows the tracked UAV and
#: the OFFSET_WORST UAVs of the largest final error. Columns of its grid.
OFFSET_PANELS = 16
OFFSET_WORST = 7
OFFSET_COLUMNS = 4


def plot_map(
    magnetic_map: MagneticMap,
    tracks_m: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]] = (),
    title: str | None = None,
) -> Figure:
    """The anomaly map in km with a colour bar in nT, and optional (x, y) tracks in metres."""
    x0, x1, y0, y1 = magnetic_map.extent_m
    fig, ax = plt.subplots(figsize=_figure_size(x1 - x0, y1 - y0), layout="constrained")
    image = _draw_map(ax, magnetic_map)
    for x, y in tracks_m:
        ax.plot(np.asarray(x) / 1e3, np.asarray(y) / 1e3, lw=1.0)
    _label_km(ax)
    name = Path(magnetic_map.source).name
    short = name if len(name) <= TITLE_CHARS else name[: TITLE_CHARS - 3] + "..."
    ax.set_title(title or f"total-field anomaly map {short} at {magnetic_map.altitude_m:g} m")
    fig.colorbar(image, ax=ax, label="total-field anomaly (nT)", shrink=0.9)
    return fig


def _figure_size(width_m: float, height_m: float) -> tuple[float, float]:
    width = 10.0
    aspect = height_m / max(width_m, 1.0)
    return width, max(2.5, min(10.0, width * aspect + 1.2))


def _draw_map(ax: Axes, magnetic_map: MagneticMap, levels: int | None = None) -> AxesImage:
    """The anomaly (nT) in km on ``ax``, white at zero whatever the map's skew, so positive
    and negative read at a glance; ``levels``: that many colours only."""
    x0, x1, y0, y1 = magnetic_map.extent_m
    values = magnetic_map.anomaly_nt
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    norm = TwoSlopeNorm(vcenter=0.0, vmin=low, vmax=high) if low < 0.0 < high else None
    return ax.imshow(values, norm=norm, origin="lower",
                     extent=(x0 / 1e3, x1 / 1e3, y0 / 1e3, y1 / 1e3),
                     cmap=plt.get_cmap("RdBu_r", levels), interpolation="nearest")


def _label_km(ax: Axes) -> None:
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")


def save_figure(fig: Figure, path: Path) -> Path:
    """Save a figure as PNG atomically, then close it."""
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    finally:
        plt.close(fig)


def plot_tracks(
    magnetic_map: MagneticMap,
    truth_m: NDArray[np.float64],
    estimate_m: NDArray[np.float64],
    dead_reckoning_m: NDArray[np.float64],
    title: str,
) -> Figure:
    """True (solid), estimated (dashed) and dead-reckoning (dotted) tracks ``(K, N, 2+)`` of
    every UAV (one colour each) over the map, zoomed on the tracks (:func:`track_extent_m`),
    with an inset of the whole map that marks where the group flew, and a legend of both."""
    x0, x1, y0, y1 = track_extent_m(truth_m, estimate_m, dead_reckoning_m)
    fig, ax = plt.subplots(figsize=_figure_size(x1 - x0, y1 - y0), layout="constrained")
    image = _draw_map(ax, magnetic_map)
    colors = [f"C{uav % 10}" for uav in range(truth_m.shape[1])]
    for uav, color in enumerate(colors):
        for poses, width, style in ((truth_m, 1.2, "-"), (estimate_m, 0.8, "--"),
                                    (dead_reckoning_m, 0.6, ":")):
            ax.plot(poses[:, uav, 0] / 1e3, poses[:, uav, 1] / 1e3, lw=width, ls=style,
                    color=color)
    ax.set_xlim(x0 / 1e3, x1 / 1e3)
    ax.set_ylim(y0 / 1e3, y1 / 1e3)
    _label_km(ax)
    ax.set_title(title)
    fig.colorbar(image, ax=ax, label="total-field anomaly (nT)", shrink=0.9)
    _draw_overview(ax, magnetic_map, truth_m, (x0, x1, y0, y1))
    handles: list[Artist] = [Line2D([], [], color="k", lw=1.2, ls="-", label="true"),
                             Line2D([], [], color="k", lw=0.8, ls="--", label="estimated"),
                             Line2D([], [], color="k", lw=0.6, ls=":",
                                    label="dead reckoning")]
    if len(colors) <= LEGEND_UAVS:
        handles += [Patch(color=color, label=f"UAV {uav}") for uav, color in enumerate(colors)]
    else:
        handles.append(Patch(color="C0", label=f"one colour per UAV ({len(colors)} UAVs; "
                                               "colours repeat every 10)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 7),
               fontsize=8)
    return fig


def track_extent_m(*tracks_m: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """``(x0, x1, y0, y1)`` m around the finite positions of ``tracks_m`` (each
    ``(K, N, 2+)``): a margin of :data:`TRACK_MARGIN_FRACTION` of their span (at least
    :data:`TRACK_MARGIN_M`), the shorter side widened about the centre to at least
    :data:`TRACK_MIN_ASPECT` of the longer."""
    xy = np.concatenate([np.asarray(track)[..., :2].reshape(-1, 2) for track in tracks_m])
    xy = xy[np.isfinite(xy).all(axis=1)]
    low, high = xy.min(axis=0), xy.max(axis=0)
    margin = max(TRACK_MARGIN_M, TRACK_MARGIN_FRACTION * float((high - low).max()))
    low, high = low - margin, high + margin
    centre, half = (low + high) / 2.0, (high - low) / 2.0
    half = np.maximum(half, TRACK_MIN_ASPECT * half.max())
    return (float(centre[0] - half[0]), float(centre[0] + half[0]),
            float(centre[1] - half[1]), float(centre[1] + half[1]))


def _draw_overview(ax: Axes, magnetic_map: MagneticMap, truth_m: NDArray[np.float64],
                   zoom_m: tuple[float, float, float, float]) -> None:
    """The whole map as an inset in the corner of ``ax`` the true tracks cross least, the
    true tracks and the zoomed area (a black frame, circled: it may be small) on it."""
    x0, x1, y0, y1 = zoom_m
    u = (truth_m[..., 0].ravel() - x0) / (x1 - x0)
    v = (truth_m[..., 1].ravel() - y0) / (y1 - y0)
    corners = [(left, bottom) for bottom in (1.0 - INSET_FRACTION, 0.0)
               for left in (1.0 - INSET_FRACTION, 0.0)]
    crossings = [np.count_nonzero((u >= left) & (u <= left + INSET_FRACTION)
                                  & (v >= bottom) & (v <= bottom + INSET_FRACTION))
                 for left, bottom in corners]
    left, bottom = corners[int(np.argmin(crossings))]
    inset = ax.inset_axes((left + 0.01, bottom + 0.01, INSET_FRACTION - 0.02,
                           INSET_FRACTION - 0.02))
    _draw_map(inset, magnetic_map)
    for uav in range(truth_m.shape[1]):
        inset.plot(truth_m[:, uav, 0] / 1e3, truth_m[:, uav, 1] / 1e3, lw=0.8,
                   color=f"C{uav % 10}")
    inset.add_patch(Rectangle((x0 / 1e3, y0 / 1e3), (x1 - x0) / 1e3, (y1 - y0) / 1e3,
                              fill=False, ec="k", lw=1.0))
    inset.plot((x0 + x1) / 2e3, (y0 + y1) / 2e3, "o", ms=7, mfc="none", mec="k")
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_title("whole map: where the group flew (frame)", fontsize=7, pad=2)


def plot_errors(time_s: NDArray[np.float64], errors_m: dict[str, NDArray[np.float64]],
                title: str) -> Figure:
    """Position error (m) against time (min), one line per labelled series, on a log scale:
    the filters' metres, the bound's and dead reckoning's kilometres on one figure."""
    fig = _plot_against_time(time_s, errors_m, "position error (m)", title)
    fig.axes[0].set_yscale("log")
    return fig


def _plot_against_time(time_s: NDArray[np.float64], series: dict[str, NDArray[np.float64]],
                       ylabel: str, title: str) -> Figure:
    fig, ax = plt.subplots(figsize=(9, 4.5), layout="constrained")
    for label, values in series.items():
        ax.plot(time_s / 60.0, values, lw=0.9, label=label)
    ax.set_xlabel("time since GNSS loss (min)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def plot_comms_rounds(rows: Sequence[dict[str, object]]) -> Figure:
    """Worst-phase gossip rounds against group size N, the schedules side by side.

    ``rows`` are :func:`coopnav.comms.schedule_report` dictionaries (keys ``n``,
    ``schedule``, ``rounds``, ``paper_bound``); the paper's bound ceil(3N/8) is drawn as a
    line for reference.
    """
    names = list(dict.fromkeys(str(row["schedule"]) for row in rows))
    sizes = np.asarray([row["n"] for row in rows], dtype=float)
    bounds = np.asarray([row["paper_bound"] for row in rows], dtype=float)
    unique, first = np.unique(sizes, return_index=True)
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.25 * len(unique) * len(names))), 4.5),
                           layout="constrained")
    width = 0.8 / len(names)
    for index, name in enumerate(names):
        mine = [row for row in rows if row["schedule"] == name]
        offset = (index - (len(names) - 1) / 2) * width
        x = np.asarray([row["n"] for row in mine], dtype=float) + offset
        ax.bar(x, np.asarray([row["rounds"] for row in mine], dtype=float), width=width,
               label=name)
    ax.plot(unique, bounds[first], "k.--", lw=1.0, label="paper's bound ceil(3N/8)")
    ax.set_xlabel("group size N (UAVs)")
    ax.set_ylabel("rounds from the worst phase (5 Hz steps)")
    ax.set_title("Steps until every UAV holds every UAV's data of one step")
    ax.legend()
    return fig


def plot_distance_errors(time_s: NDArray[np.float64], error_m: NDArray[np.float64],
                         measured: NDArray[np.bool_], title: str) -> Figure:
    """CRL inter-UAV distance error against time: mean over measured and not-measured pairs
    (NaN errors, of pairs with a UAV lost, are left out)."""
    series = {}
    for label, keep in (("measured pairs", measured), ("not measured", ~measured)):
        errors = error_m[:, keep]
        finite = np.isfinite(errors)
        if finite.any():
            per_step = np.where(finite, errors, 0.0).sum(axis=1) / finite.sum(axis=1)
            series[f"{label}: mean {errors[finite].mean():.3f} m"] = per_step
    return _plot_against_time(time_s, series, "|estimated - true| distance (m)", title)


def offset_panel_uavs(final_error_nt: NDArray[np.float64], tracked: int) -> list[int]:
    """The UAVs the offsets figure shows, in order: all of them up to
    :data:`OFFSET_PANELS`; beyond, the tracked UAV, then the :data:`OFFSET_WORST` others of
    the largest final |estimate - truth| ``final_error_nt`` ``(N,)`` (NaN counts as least)."""
    n = final_error_nt.size
    if n <= OFFSET_PANELS:
        return list(range(n))
    error = np.where(np.isfinite(final_error_nt), final_error_nt, -np.inf)
    error[tracked] = np.inf
    return [int(uav) for uav in np.argsort(-error, kind="stable")[:OFFSET_WORST + 1]]


def plot_offsets(time_s: NDArray[np.float64], estimate_nt: NDArray[np.float64],
                 sigma_nt: NDArray[np.float64], truth_nt: NDArray[np.float64], tracked: int,
                 title: str) -> Figure:
    """Each UAV's estimated magnetometer offset with its +/- 2 sigma band against the true
    offset (nT), over time since GNSS loss (s): one panel per UAV of
    :func:`offset_panel_uavs`, the arrays ``(R, N)`` per radio step at ``time_s`` ``(R,)``."""
    uavs = offset_panel_uavs(np.abs(estimate_nt[-1] - truth_nt[-1]), tracked)
    columns = min(OFFSET_COLUMNS, len(uavs))
    rows = -(-len(uavs) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns, 2.6 * rows + 0.8),
                             layout="constrained", squeeze=False, sharex=True)
    for ax, uav in zip(axes.flat, uavs, strict=False):
        estimate, band = estimate_nt[:, uav], 2.0 * sigma_nt[:, uav]
        ax.fill_between(time_s, estimate - band, estimate + band, color="tab:blue", alpha=0.25,
                        lw=0, label="estimate +/- 2 sigma")
        ax.plot(time_s, estimate, lw=0.9, color="tab:blue", label="estimate")
        ax.plot(time_s, truth_nt[:, uav], lw=1.1, color="k", ls="--", label="truth")
        ax.set_title(f"UAV {uav}" + (" (tracked)" if uav == tracked else ""), fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(uavs):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("offset (nT)")
    for ax in axes.flat[max(0, len(uavs) - columns):len(uavs)]:
        ax.set_xlabel("time since GNSS loss (s)")
        ax.xaxis.set_tick_params(labelbottom=True)
    axes.flat[0].legend(fontsize=8)
    shown = "" if len(uavs) == truth_nt.shape[1] else (
        f" (of {truth_nt.shape[1]} UAVs: UAV {tracked} and the {len(uavs) - 1} of largest "
        "final |estimate - truth|)")
    fig.suptitle(title + shown)
    return fig


def plot_particle_snapshots(magnetic_map: MagneticMap, snapshots: Sequence[Snapshot],
                            tracked: int, title: str) -> Figure:
    """The tracked UAV's particle cloud, true and estimated position at a few times, each
    panel zoomed on the cloud over the map (km), with one legend below."""
    shown = list(snapshots)[:SNAPSHOT_PANELS]
    fig, axes = plt.subplots(1, len(shown), figsize=(3.2 * len(shown), 4.0),
                             layout="constrained", squeeze=False)
    for ax, snap in zip(axes[0], shown, strict=True):
        _draw_cloud(ax, magnetic_map, snap, tracked)
    axes[0, 0].set_ylabel("y north (km)")
    handles = [Line2D([], [], ls="", marker="o", ms=3, color="0.25",
                      label="particles (thinned), at the filter time k - s"),
               Line2D([], [], ls="", marker="*", ms=10, color="gold", mec="k",
                      label="true position at k"),
               Line2D([], [], ls="", marker="X", ms=8, color="tab:orange", mec="k",
                      label="estimate at k")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8)
    fig.suptitle(title)
    return fig


def animation_frames(snapshots: Sequence[Snapshot]) -> list[int]:
    """Indices of the snapshots that the flight GIF shows: evenly spread, the last included,
    at most :data:`ANIMATION_FRAMES_PER_MINUTE` per minute of flight (and at least
    :data:`ANIMATION_MIN_FRAMES`): more frames add size, not understanding."""
    if not snapshots:
        return []
    minutes = (snapshots[-1].time_s - snapshots[0].time_s) / 60.0
    count = min(len(snapshots), max(ANIMATION_MIN_FRAMES,
                                    round(ANIMATION_FRAMES_PER_MINUTE * minutes)))
    return sorted(set(np.linspace(0, len(snapshots) - 1, count).round().astype(int).tolist()))


def animate_flight(magnetic_map: MagneticMap, snapshots: Sequence[Snapshot], tracked: int,
                   path: Path, fps: int = 4) -> Path:
    """A GIF of the flight: the group's true and estimated positions over the map zoomed on
    the group (left), the tracked UAV's particle cloud (right), at the frames of
    :func:`animation_frames`. Drawn for a GIF's palette: few map colours, opaque markers,
    a small figure, so that a minute of flight takes well under 1 MB."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, (ax_map, ax_cloud) = plt.subplots(1, 2, figsize=ANIMATION_SIZE_IN, dpi=ANIMATION_DPI,
                                           layout="constrained", width_ratios=(2.0, 1))
    _draw_map(ax_map, magnetic_map, ANIMATION_MAP_LEVELS)
    positions = np.array([np.concatenate([snap.truth_xy_m, snap.estimate_xy_m])
                          for snap in snapshots])
    x0, x1, y0, y1 = track_extent_m(positions)
    ax_map.set_xlim(x0 / 1e3, x1 / 1e3)
    ax_map.set_ylim(y0 / 1e3, y1 / 1e3)
    truth = ax_map.scatter([], [], s=30, facecolors="none", edgecolors="k", label="true")
    estimate = ax_map.scatter([], [], s=12, marker="x", c="tab:orange", label="estimated")
    ax_map.legend(loc="upper right", fontsize=7)
    _label_km(ax_map)
    ax_map.tick_params(labelsize=7)
    fig.suptitle(f"UAV group (left) and UAV {tracked}'s particle cloud (right) over the "
                 "magnetic map", fontsize=9)
    frames = animation_frames(snapshots)

    def frame(index: int) -> None:
        snap = snapshots[index]
        truth.set_offsets(snap.truth_xy_m / 1e3)
        estimate.set_offsets(snap.estimate_xy_m / 1e3)
        ax_map.set_title(f"group at t = {snap.time_s / 60:.1f} min", fontsize=8)
        ax_cloud.clear()
        _draw_cloud(ax_cloud, magnetic_map, snap, tracked, ANIMATION_MAP_LEVELS)

    animation = FuncAnimation(fig, frame, frames=frames)
    try:
        return write_atomic(path, lambda tmp: animation.save(
            tmp, writer=PillowWriter(fps=fps), dpi=ANIMATION_DPI))
    finally:
        plt.close(fig)


def _draw_cloud(ax: Axes, magnetic_map: MagneticMap, snap: Snapshot, tracked: int,
                levels: int | None = None) -> None:
    """The cloud (km) about the true position, wide enough for the cloud and the estimate."""
    centre = snap.truth_xy_m[tracked]
    points = np.vstack([snap.particles_xy_m, snap.estimate_xy_m[tracked][None]])
    finite = points[np.isfinite(points).all(axis=1)]
    spread = float(np.abs(finite - centre).max()) if finite.size else 0.0
    half = max(CLOUD_MIN_HALF_WIDTH_M, 1.2 * spread)
    _draw_map(ax, magnetic_map, levels)
    ax.scatter(snap.particles_xy_m[:, 0] / 1e3, snap.particles_xy_m[:, 1] / 1e3, s=1,
               c="0.25", linewidths=0, label="particles (thinned)")
    ax.plot(*(centre / 1e3), "*", ms=12, c="gold", mec="k", label="true position")
    ax.plot(*(snap.estimate_xy_m[tracked] / 1e3), "X", ms=9, c="tab:orange", mec="k",
            label="estimate")
    ax.set_xlim((centre[0] - half) / 1e3, (centre[0] + half) / 1e3)
    ax.set_ylim((centre[1] - half) / 1e3, (centre[1] + half) / 1e3)
    ax.ticklabel_format(useOffset=False)
    ax.set_xlabel("x east (km)", fontsize=8)
    ax.set_title(f"t = {snap.time_s / 60:.1f} min", fontsize=9)
    ax.tick_params(labelsize=7)
