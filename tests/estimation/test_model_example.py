"""The worked example of docs/method.md section 8, run: a likelihood added in one place works
in the compiled kernel, in the NumPy backend and in a whole trial."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from regression_cases import fly, regression_map
from scipy import stats

from coopnav.config import resolve_config
from coopnav.estimation import kernels, reference
from coopnav.estimation._weight_grid import weight_grid
from coopnav.estimation.likelihoods import LIKELIHOODS
from coopnav.estimation.offsets import no_offsets

METHOD = Path(__file__).resolve().parents[2] / "docs" / "method.md"


def example_code() -> str:
    """The Python block of section 8's "A likelihood"."""
    text = METHOD.read_text(encoding="utf-8")
    section = text[text.index("### A likelihood"):text.index("### A state")]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    assert len(blocks) == 1, "section 8 should show one Python example of a likelihood"
    return blocks[0]


@pytest.fixture(scope="module")
def laplace():
    exec(compile(example_code(), str(METHOD), "exec"), {})
    yield LIKELIHOODS["laplace"]
    del LIKELIHOODS["laplace"]


@pytest.fixture(scope="module")
def navigation_map():
    return regression_map()


def test_the_example_weighs_by_the_laplace_density(laplace, navigation_map):
    px = np.linspace(3000.0, 30000.0, 700)
    py = np.full(700, 6000.0)
    rel = np.array([[0.0, 0.0], [0.0, 1000.0], [0.0, 2000.0]])
    readings = np.array([20.0, -35.0, 60.0])
    sigma = np.array([10.0, 5.0, 20.0])
    factors = np.array([laplace.factor(s, 0.0) for s in sigma])
    args = (px, py, np.ones(700), np.zeros(700), rel, readings, factors, *no_offsets(700, 3),
            *weight_grid(navigation_map).kernel_args())
    got, numpy = np.empty(700), np.empty(700)
    kernels.log_likelihood(laplace.parameters(), laplace.scale(0.0), *args, got)
    reference.log_likelihood(laplace.parameters(), laplace.scale(0.0), *args, numpy)
    predicted = navigation_map.interpolate(px[:, None] + rel[:, 0], py[:, None] + rel[:, 1])
    b = sigma / np.sqrt(2.0)
    density = stats.laplace.logpdf(readings - predicted, scale=b) - stats.laplace.logpdf(
        0.0, scale=b)
    np.testing.assert_allclose(got, density.sum(axis=1), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(numpy, got, rtol=1e-12, atol=1e-12)


def test_the_example_is_a_setting_and_flies_on_both_backends(laplace, navigation_map):
    assert resolve_config(overrides=["filter.likelihood=laplace"]).filter.likelihood == "laplace"
    compiled = fly("tracked-4", navigation_map, "filter.likelihood=laplace")
    numpy = fly("tracked-4", navigation_map, "filter.likelihood=laplace", "filter.backend=numpy")
    np.testing.assert_allclose(numpy.estimate, compiled.estimate, rtol=0, atol=1e-9)
    error = np.linalg.norm(compiled.estimate[-1, :, :2] - compiled.truth[-1, :, :2], axis=-1)
    assert np.all(error < 100.0), "the Laplace filter should track as the Gaussian does"
