"""Figures: maps with tracks (more plots join with the simulator and the studies)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import TwoSlopeNorm
from numpy.typing import NDArray

from coopnav.atomic import write_atomic

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from coopnav.maps import MagneticMap
    from coopnav.simulation import Snapshot

#: Longest map name shown in a title; synthetic maps carry their whole parameter list.
TITLE_CHARS = 60
#: Panels of the particle-snapshot figure, and the smallest half-width of a panel, m.
SNAPSHOT_PANELS = 6
CLOUD_MIN_HALF_WIDTH_M = 300.0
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
    width = 10.0
    aspect = (y1 - y0) / max(x1 - x0, 1.0)
    fig, ax = plt.subplots(figsize=(width, max(2.5, min(10.0, width * aspect + 1.2))),
                           layout="constrained")
    values = magnetic_map.anomaly_nt
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    # White at zero anomaly, whatever the map's skew, so positive and negative read at a glance.
    norm = TwoSlopeNorm(vcenter=0.0, vmin=low, vmax=high) if low < 0.0 < high else None
    image = ax.imshow(
        values,
        norm=norm,
        origin="lower",
        extent=(x0 / 1e3, x1 / 1e3, y0 / 1e3, y1 / 1e3),
        cmap="RdBu_r",
        interpolation="nearest",
    )
    for x, y in tracks_m:
        ax.plot(np.asarray(x) / 1e3, np.asarray(y) / 1e3, lw=1.0)
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    name = Path(magnetic_map.source).name
    short = name if len(name) <= TITLE_CHARS else name[: TITLE_CHARS - 3] + "..."
    ax.set_title(title or f"{short} at {magnetic_map.altitude_m:g} m")
    fig.colorbar(image, ax=ax, label="total-field anomaly (nT)", shrink=0.9)
    return fig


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
    """True (solid), estimated (dashed) and dead-reckoning (dotted) tracks ``(K, N, 2+)``
    of every UAV on the map."""
    fig = plot_map(magnetic_map, title=title)
    ax = fig.axes[0]
    for uav in range(truth_m.shape[1]):
        (line,) = ax.plot(truth_m[:, uav, 0] / 1e3, truth_m[:, uav, 1] / 1e3, lw=1.2)
        ax.plot(estimate_m[:, uav, 0] / 1e3, estimate_m[:, uav, 1] / 1e3, lw=0.8, ls="--",
                color=line.get_color())
        ax.plot(dead_reckoning_m[:, uav, 0] / 1e3, dead_reckoning_m[:, uav, 1] / 1e3, lw=0.6,
                ls=":", color=line.get_color())
    return fig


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
    """The tracked UAV's particle cloud at a few times, zoomed on it, over the map."""
    shown = list(snapshots)[:SNAPSHOT_PANELS]
    fig, axes = plt.subplots(1, len(shown), figsize=(3.2 * len(shown), 3.6),
                             layout="constrained", squeeze=False)
    for ax, snap in zip(axes[0], shown, strict=True):
        _draw_cloud(ax, magnetic_map, snap, tracked)
    fig.suptitle(title)
    return fig


def animate_flight(magnetic_map: MagneticMap, snapshots: Sequence[Snapshot], tracked: int,
                   path: Path, fps: int = 6) -> Path:
    """A GIF of the flight: the group over the map (left) and the tracked UAV's cloud (right)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, (ax_map, ax_cloud) = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained",
                                           width_ratios=(2.2, 1))
    x0, x1, y0, y1 = magnetic_map.extent_m
    ax_map.imshow(magnetic_map.anomaly_nt, origin="lower", cmap="RdBu_r",
                  extent=(x0 / 1e3, x1 / 1e3, y0 / 1e3, y1 / 1e3))
    truth = ax_map.scatter([], [], s=14, c="k", label="truth")
    estimate = ax_map.scatter([], [], s=14, marker="x", c="tab:orange", label="estimate")
    ax_map.legend(loc="upper right")
    ax_map.set_xlabel("x east (km)")
    ax_map.set_ylabel("y north (km)")

    def frame(index: int) -> None:
        snap = snapshots[index]
        truth.set_offsets(snap.truth_xy_m / 1e3)
        estimate.set_offsets(snap.estimate_xy_m / 1e3)
        ax_map.set_title(f"t = {snap.time_s / 60:.1f} min")
        ax_cloud.clear()
        _draw_cloud(ax_cloud, magnetic_map, snap, tracked)

    animation = FuncAnimation(fig, frame, frames=len(snapshots))
    try:
        return write_atomic(path, lambda tmp: animation.save(tmp, writer=PillowWriter(fps=fps)))
    finally:
        plt.close(fig)


def _draw_cloud(ax: Axes, magnetic_map: MagneticMap, snap: Snapshot, tracked: int) -> None:
    centre = snap.truth_xy_m[tracked]
    spread = np.abs(snap.particles_xy_m - centre).max() if snap.particles_xy_m.size else 0.0
    half = max(CLOUD_MIN_HALF_WIDTH_M, 1.2 * spread)
    x0, x1, y0, y1 = magnetic_map.extent_m
    ax.imshow(magnetic_map.anomaly_nt, origin="lower", cmap="RdBu_r", extent=(x0, x1, y0, y1))
    ax.scatter(snap.particles_xy_m[:, 0], snap.particles_xy_m[:, 1], s=1, c="0.2", alpha=0.4,
               label="particles")
    ax.plot(*centre, "*", ms=12, c="gold", mec="k", label="truth")
    ax.plot(*snap.estimate_xy_m[tracked], "X", ms=9, c="tab:orange", mec="k", label="estimate")
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_title(f"t = {snap.time_s / 60:.1f} min", fontsize=9)
    ax.tick_params(labelsize=7)
