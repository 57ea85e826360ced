"""The group shape's rotation error and the relative-position error after it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import orthogonal_procrustes

from coopnav.config import resolve_config
from coopnav.metrics import best_fit_rotation, shape_error_series, summarize
from coopnav.results import timeseries_dataset
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map


def _rotate(xy: np.ndarray, angle: np.ndarray) -> np.ndarray:
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return np.stack([cos * xy[..., 0] - sin * xy[..., 1],
                     sin * xy[..., 0] + cos * xy[..., 1]], axis=-1)


def test_a_shape_rotated_by_a_known_angle_gives_that_angle_and_no_residual():
    rng = np.random.default_rng(4)
    truth = rng.normal(0.0, 2000.0, (6, 5, 2)) + np.array([1e5, 4e4])
    angles = np.radians([10.0, -13.8, 0.0, 90.0, 179.0, -120.0])
    estimate = _rotate(truth - truth.mean(axis=1, keepdims=True), angles)
    estimate += rng.normal(0.0, 5e3, (6, 1, 2))  # a common translation: not a shape error
    rotation, residual = best_fit_rotation(estimate, truth)
    np.testing.assert_allclose(rotation, angles, rtol=0, atol=1e-12)
    np.testing.assert_allclose(residual, 0.0, rtol=0, atol=1e-8)


def test_rotation_and_residual_agree_with_scipys_orthogonal_procrustes():
    rng = np.random.default_rng(11)
    truth = rng.normal(0.0, 1000.0, (20, 7, 2))
    estimate = _rotate(truth, rng.uniform(-0.5, 0.5, 20)) + rng.normal(0.0, 30.0, (20, 7, 2))
    rotation, residual = best_fit_rotation(estimate, truth)
    for row in range(20):
        a = truth[row] - truth[row].mean(axis=0)
        b = estimate[row] - estimate[row].mean(axis=0)
        # a @ r ~ b: points as rows, so r is the transpose of Rot(theta).
        r, _ = orthogonal_procrustes(a, b)
        assert rotation[row] == pytest.approx(math.atan2(r[0, 1], r[0, 0]), abs=1e-12)
        expected = np.sqrt(np.mean(np.sum((b @ r.T - a) ** 2, axis=1)))
        assert residual[row] == pytest.approx(expected, rel=1e-10)


def test_uavs_without_a_position_are_left_out_and_a_lone_uav_has_no_shape():
    rng = np.random.default_rng(2)
    truth = rng.normal(0.0, 500.0, (3, 4, 2))
    estimate = _rotate(truth, np.array([0.2, -0.1, 0.3])) + rng.normal(0, 10.0, (3, 4, 2))
    holed = estimate.copy()
    holed[0, 1] = np.nan
    holed[1, :3] = np.nan
    rotation, residual = best_fit_rotation(holed, truth)
    alone_rotation, alone_residual = best_fit_rotation(estimate[:1, [0, 2, 3]],
                                                       truth[:1, [0, 2, 3]])
    assert rotation[0] == pytest.approx(alone_rotation[0], abs=1e-12)
    assert residual[0] == pytest.approx(alone_residual[0], rel=1e-12)
    assert np.isnan(rotation[1]) and np.isnan(residual[1])
    assert np.isfinite(rotation[2])


def _trial(estimator: str):
    config = resolve_config(None, "demo", [
        "scenario.n_uavs=4", "scenario.duration_s=30", "filter.particles=300",
        "filter.mode='tracked'", f"estimator='{estimator}'", "output.timeseries=false",
        "output.plots=false", "output.particle_snapshots=0"])
    return run_trial(config, 1, load_navigation_map(config.map))


def test_a_trials_summary_and_time_series_carry_the_shapes_errors():
    record = _trial("cooperative")
    rotation, residual = shape_error_series(record)
    assert rotation.shape == residual.shape == record.radio_step_k.shape
    ready = record.filter_radio_step[:, record.config.scenario.tracked_uav] >= 0
    assert np.isfinite(rotation[ready]).all() and np.isnan(rotation[~ready]).all()
    summary = summarize(record)
    assert summary["shape_rotation_error_deg"] == pytest.approx(
        math.degrees(math.sqrt(np.mean(rotation[ready] ** 2))))
    assert summary["shape_error_after_rotation_m"] == pytest.approx(np.mean(residual[ready]))
    # A residual after the best rotation is no larger than the shape's error without it.
    tracked = record.config.scenario.tracked_uav
    steps = record.radio_step_k[record.filter_radio_step[ready, tracked]]
    truth = record.truth[steps][:, :, :2]
    crl = record.crl_xy_m[ready]
    unrotated = np.sqrt(np.mean(np.sum(((crl - crl.mean(axis=1, keepdims=True))
                                        - (truth - truth.mean(axis=1, keepdims=True))) ** 2,
                                       axis=-1), axis=1))
    assert (residual[ready] <= unrotated + 1e-9).all()
    dataset = timeseries_dataset(record)
    np.testing.assert_allclose(dataset["shape_rotation_deg"].values, np.degrees(rotation))
    summary_dr = summarize(_trial("dead-reckoning"))
    assert summary_dr["shape_rotation_error_deg"] is None
    assert summary_dr["shape_error_after_rotation_m"] is None
