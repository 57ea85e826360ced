"""Fixtures of the estimator tests that fly trials: a private map cache and a small map."""

from __future__ import annotations

import pytest

from coopnav.maps import synthetic_map


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("COOPNAV_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="session")
def small_map():
    """A 40 x 14 km synthetic map at 200 m, room for a few minutes of flight."""
    return synthetic_map(seed=5, width_km=40.0, height_km=14.0, spacing_m=200.0, cache=False)
