"""Figures of the studies: empirical CDFs and box plots of per-trial errors, as PNG and SVG."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from coopnav.atomic import write_atomic
from coopnav.experiments._spec import metric_values

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: The formats every study figure is written in.
FORMATS = ("png", "svg")
#: The per-trial metric the study figures show, and its axis label.
ERROR_METRIC = "mean_position_error_m"
ERROR_AXIS = "tracked UAV's error averaged over the flight (m)"


def save_png_svg(fig: Figure, out_dir: Path, stem: str) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.svg`` in ``out_dir`` atomically; close it."""
    def writer(fmt: str) -> Callable[[Path], None]:
        return lambda tmp: fig.savefig(tmp, dpi=120, format=fmt)

    try:
        return [write_atomic(out_dir / f"{stem}.{fmt}", writer(fmt)) for fmt in FORMATS]
    finally:
        plt.close(fig)


def empirical_cdf(values: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                         NDArray[np.float64]]:
    """Sorted values and the fraction of values at or below each: ``(x, i / n)``."""
    x = np.sort(np.asarray(values, dtype=np.float64))
    return x, np.arange(1, x.size + 1) / max(x.size, 1)


def plot_cdfs(series: dict[str, NDArray[np.float64]], xlabel: str, title: str,
              baseline: str | None = None) -> Figure:
    """One empirical CDF step curve per entry of ``series``; ``baseline`` drawn thick black."""
    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    for label, values in series.items():
        if values.size == 0:
            continue
        x, p = empirical_cdf(values)
        style = {"color": "black", "lw": 2.5} if label == baseline else {"lw": 1.5}
        shown = f"{label} (baseline)" if label == baseline else label
        ax.step(np.concatenate(([x[0]], x)), np.concatenate(([0.0], p)), where="post",
                label=f"{shown}, {values.size} trials", **style)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of trials")
    ax.set_ylim(0.0, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def plot_boxes(groups: dict[str, dict[str, NDArray[np.float64]]], ylabel: str,
               title: str) -> Figure:
    """Box plots side by side within each group: whiskers at min and max, boxes at the
    quartiles, a line at the median. ``groups`` maps a group label (the x tick) to its
    variants (the boxes, coloured alike across groups)."""
    variants = list(dict.fromkeys(v for boxes in groups.values() for v in boxes))
    width = 0.8 / max(len(variants), 1)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    for j, variant in enumerate(variants):
        data, where = [], []
        for i, boxes in enumerate(groups.values()):
            values = boxes.get(variant)
            if values is not None and values.size:
                data.append(values)
                where.append(i + (j - (len(variants) - 1) / 2) * width)
        if not data:
            continue
        colour = colours[j % len(colours)]
        ax.boxplot(data, positions=where, widths=width * 0.9, whis=(0, 100), patch_artist=True,
                   boxprops={"facecolor": colour, "alpha": 0.5},
                   medianprops={"color": "black"}, manage_ticks=False)
        ax.plot([], [], color=colour, lw=6, alpha=0.5, label=variant)
    ax.set_xticks(range(len(groups)), list(groups))
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return fig


def write_error_cdfs(folders: dict[str, Path], cases: dict[str, str], out_dir: Path,
                     stem: str, title: str, baseline: str | None = None) -> list[Path]:
    """CDFs of the per-trial error of ``cases`` (legend label to case label) that are in
    ``folders``, as ``stem.png`` and ``stem.svg``; nothing when none is."""
    series = {legend: metric_values(folders[label], ERROR_METRIC)
              for legend, label in cases.items() if label in folders}
    if not series:
        return []
    return save_png_svg(plot_cdfs(series, ERROR_AXIS, title, baseline), out_dir, stem)


def write_error_boxes(folders: dict[str, Path], layout: dict[str, dict[str, str]],
                      out_dir: Path, title: str) -> list[Path]:
    """Box plots of the per-trial error, ``layout`` mapping each group (x tick) to its
    variants' case labels, as ``boxes.png`` and ``boxes.svg``; cases not in ``folders`` are
    left out, and nothing is written when none is there."""
    groups = {group: {variant: metric_values(folders[label], ERROR_METRIC)
                      for variant, label in variants.items() if label in folders}
              for group, variants in layout.items()}
    groups = {group: boxes for group, boxes in groups.items() if boxes}
    if not groups:
        return []
    return save_png_svg(plot_boxes(groups, ERROR_AXIS, title), out_dir, "boxes")
