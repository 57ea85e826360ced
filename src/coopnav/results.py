"""What a run writes: summary.json, the resolved config, the time series and the plots."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from coopnav.atomic import write_dataset, write_text
from coopnav.config import config_to_toml
from coopnav.maps import MagneticMap
from coopnav.metrics import (
    distance_error_series,
    offset_series,
    position_errors_m,
    shape_error_series,
)
from coopnav.simulation import Snapshot, TrialRecord

# Positions stay float64 (centimetres at hundreds of km); the rest is stored as float32.

#: Longest track plotted per UAV; longer ones are thinned evenly (the figure looks the same).
PLOT_POINTS = 4000
#: The magnetic-offset arrays of a trial that estimated them, with their netCDF long names.
OFFSET_LONG_NAMES = {
    "offset_nt": "magnetometer offset (bias + drift) of each UAV, the tracked UAV's particle "
                 "filter's estimate",
    "offset_sigma_nt": "standard deviation of offset_nt",
    "map_offset_nt": "map-error part of each UAV's magnetic offset, the tracked UAV's particle "
                     "filter's estimate (NaN without map-error states)",
    "map_offset_sigma_nt": "standard deviation of map_offset_nt",
    "true_offset_nt": "true magnetometer offset of each UAV (faults.mag_bias: bias + random "
                      "part + drift * t)",
}


def timeseries_dataset(record: TrialRecord) -> xr.Dataset:
    """Truth, odometry, sensor readings and estimates per UAV and step as an xarray Dataset."""
    time = record.time_s
    uav = np.arange(record.truth.shape[1])
    odometry_pad = np.full((1, uav.size), np.nan)
    data: dict[str, Any] = {}
    for prefix, poses in (("truth", record.truth), ("estimate", record.estimate),
                          ("dr", record.dead_reckoning)):
        data[f"{prefix}_x_m"] = (("time", "uav"), poses[..., 0])
        data[f"{prefix}_y_m"] = (("time", "uav"), poses[..., 1])
        data[f"{prefix}_heading_rad"] = (("time", "uav"), poses[..., 2].astype(np.float32))
    for name, values in (("speed_true_mps", record.speed_true_mps),
                         ("yaw_rate_true_rps", record.yaw_rate_true_rps),
                         ("speed_measured_mps", record.speed_measured_mps),
                         ("yaw_rate_measured_rps", record.yaw_rate_measured_rps)):
        data[name] = (("time", "uav"), np.vstack([odometry_pad, values]).astype(np.float32))
    for name, poses in (("position_error_m", record.estimate),
                        ("dr_position_error_m", record.dead_reckoning)):
        data[name] = (("time", "uav"), position_errors_m(poses, record.truth).astype(np.float32))
    if record.crlb_sigma_m is not None:
        data["crlb_drms_m"] = (("time", "uav"), record.crlb_sigma_m.astype(np.float32),
                               {"units": "m", "long_name": "accuracy bound of each UAV's "
                                "position: DRMS of the group's posterior Cramer-Rao bound"})
    data["partner"] = (("radio_time", "uav"), record.partner)
    data["range_m"] = (("radio_time", "uav"), record.range_m)
    data["magnetic_nt"] = (("radio_time", "uav"), record.magnetic_nt)
    data["lag_steps"] = (("radio_time", "uav"), record.lag_steps)
    data["lost_at_s"] = (("uav",), record.lost_at_s)
    if np.isfinite(record.ess).any():
        data["filter_x_m"] = (("radio_time", "uav"), record.filter_estimate[..., 0])
        data["filter_y_m"] = (("radio_time", "uav"), record.filter_estimate[..., 1])
        data["filter_heading_rad"] = (("radio_time", "uav"),
                                      record.filter_estimate[..., 2].astype(np.float32))
        data["filter_radio_step"] = (("radio_time", "uav"), record.filter_radio_step)
        data["crl_x_m"] = (("radio_time", "uav"), record.crl_xy_m[..., 0])
        data["crl_y_m"] = (("radio_time", "uav"), record.crl_xy_m[..., 1])
        data["ess"] = (("radio_time", "uav"), record.ess.astype(np.float32))
        rotation, residual = shape_error_series(record)
        data["shape_rotation_deg"] = (("radio_time",), np.degrees(rotation))
        data["shape_error_after_rotation_m"] = (("radio_time",), residual)
    for name, long_name in OFFSET_LONG_NAMES.items():
        values = getattr(record, name)
        if values is not None:
            data[name] = (("radio_time", "uav"), values.astype(np.float32),
                          {"units": "nT", "long_name": long_name})
    coords = {"time": ("time", time, {"units": "s"}), "uav": uav,
              "radio_time": ("radio_time", record.radio_step_k * record.dt_s, {"units": "s"})}
    attrs = {"estimator": record.config.estimator, "schedule": record.schedule.name,
             "seed": -1 if record.seed is None else record.seed,
             "heading_convention": "rad from east, counter-clockwise; x east, y north (m)"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def write_run(record: TrialRecord, summary: dict[str, Any], navigation_map: MagneticMap,
              out_dir: Path) -> list[Path]:
    """Write a run's files into ``out_dir`` (created if missing); returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [
        write_text(out_dir / "config.toml", config_to_toml(record.config)),
        write_text(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n"),
    ]
    if record.config.output.timeseries:
        written.append(write_dataset(timeseries_dataset(record), out_dir / "timeseries.nc"))
    if record.config.output.plots or record.config.output.animate:
        # matplotlib takes half a second to import: only runs that plot pay for it.
        from coopnav import plots
    if record.config.output.plots:
        stride = max(1, record.truth.shape[0] // PLOT_POINTS)
        label = f"{record.config.estimator}, N = {record.config.scenario.n_uavs}"
        tracks = plots.plot_tracks(
            navigation_map, record.truth[::stride], record.estimate[::stride],
            record.dead_reckoning[::stride],
            f"true (solid), estimated (dashed), dead reckoning (dotted); {label}")
        written.append(plots.save_figure(tracks, out_dir / "tracks.png"))
        tracked = record.config.scenario.tracked_uav
        errors = {
            f"UAV {tracked} {record.config.estimator}":
                position_errors_m(record.estimate, record.truth)[::stride, tracked],
            f"UAV {tracked} dead reckoning":
                position_errors_m(record.dead_reckoning, record.truth)[::stride, tracked],
        }
        if record.config.estimator == "dead-reckoning":
            errors.popitem()
        if record.crlb_sigma_m is not None:
            errors[f"UAV {tracked} accuracy bound (PCRB, DRMS)"] = \
                record.crlb_sigma_m[::stride, tracked]
        figure = plots.plot_errors(record.time_s[::stride], errors, f"position error; {label}")
        written.append(plots.save_figure(figure, out_dir / "error.png"))
        if record.config.scenario.n_uavs > 1:
            figure = plots.plot_distance_errors(*distance_error_series(record),
                                                f"inter-UAV distance error; {label}")
            written.append(plots.save_figure(figure, out_dir / "distance_error.png"))
        offsets = offset_series(record)
        radio_steps = record.radio_step_k.size
        if offsets is not None and radio_steps:
            rows = (np.linspace(0, radio_steps - 1, min(radio_steps, PLOT_POINTS))
                    .round().astype(int))
            estimate, sigma, truth = (values[rows] for values in offsets)
            figure = plots.plot_offsets(
                record.radio_step_k[rows] * record.dt_s, estimate, sigma, truth,
                tracked, f"magnetometer offset: UAV {tracked}'s filter estimate +/- 2 sigma "
                f"against the truth; {label}")
            written.append(plots.save_figure(figure, out_dir / "offsets.png"))
        if record.snapshots:
            figure = plots.plot_particle_snapshots(
                navigation_map, _spread(record.snapshots), tracked,
                f"particle cloud of UAV {tracked}; {label}")
            written.append(plots.save_figure(figure, out_dir / "particles.png"))
    if record.config.output.animate and record.snapshots:
        written.append(plots.animate_flight(navigation_map, record.snapshots,
                                            record.config.scenario.tracked_uav,
                                            out_dir / "flight.gif"))
    return written


def _spread(snapshots: list[Snapshot]) -> list[Snapshot]:
    """At most :data:`coopnav.plots.SNAPSHOT_PANELS` snapshots, evenly over the flight, the
    last included."""
    from coopnav.plots import SNAPSHOT_PANELS

    picks = np.linspace(0, len(snapshots) - 1, min(SNAPSHOT_PANELS, len(snapshots)))
    return [snapshots[i] for i in picks.round().astype(int)]
