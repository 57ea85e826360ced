"""Radial power spectra of gridded fields and the crustal spectrum model fitted to them.

The synthetic default map's spectral slope and source depth (:mod:`coopnav.maps._synthetic`)
were fitted to the Kansas grid (docs/method.md section 7) with these two functions:
``radial_power_spectrum(values, dx, dy, taper="hann")`` on the raw grid, then
``fit_crustal_spectrum`` over the whole returned wavenumber range.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coopnav.errors import CoopnavError

Taper = Literal["none", "hann", "tukey"]
Detrend = Literal["mean", "plane"]

#: Parameters of the crustal model log P = c - beta log k - 2 k h: the fit needs more points.
CRUSTAL_MODEL_PARAMETERS = 3


def wavenumber_grid(shape: tuple[int, int], dx_m: float, dy_m: float) -> NDArray[np.float64]:
    """Radial wavenumber ``|k|`` in rad/m of every coefficient of ``numpy.fft.rfft2``.

    Parameters
    ----------
    shape
        Grid shape ``(ny, nx)``, rows along y.
    dx_m, dy_m
        Grid spacings in metres.

    Returns
    -------
    numpy.ndarray
        Shape ``(ny, nx // 2 + 1)``, the layout of ``rfft2`` of a ``(ny, nx)`` grid.
    """
    ny, nx = shape
    ky = 2.0 * np.pi * np.fft.fftfreq(ny, d=dy_m)
    kx = 2.0 * np.pi * np.fft.rfftfreq(nx, d=dx_m)
    return np.hypot(ky[:, None], kx[None, :])


def radial_power_spectrum(
    values: ArrayLike,
    dx_m: float,
    dy_m: float,
    n_bins: int | None = None,
    taper: Taper = "none",
    tukey_alpha: float = 0.5,
    detrend: Detrend = "mean",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Radially averaged periodogram of a grid.

    Parameters
    ----------
    values
        Field on a regular grid, shape ``(ny, nx)`` with rows along y (nT for a map); no NaN.
    dx_m, dy_m
        Grid spacings in metres (for geographic grids, the local metric spacings).
    n_bins
        Number of equal-width wavenumber bins between the lowest nonzero wavenumber
        ``2 pi / max(Lx, Ly)`` and ``pi / max(dx, dy)``, above which annuli are incomplete.
        Default: bins one lattice step ``2 pi / min(Lx, Ly)`` wide, the resolution of the grid.
    taper
        ``"none"`` for periodic grids (a synthetic map); ``"hann"`` or ``"tukey"`` (cosine
        edges over a fraction ``tukey_alpha`` of each axis) for real, non-periodic grids, whose
        edge jumps would otherwise leak power to high wavenumbers.
    tukey_alpha
        Tapered fraction of each axis for ``taper="tukey"``, in [0, 1].
    detrend
        Remove the ``"mean"`` or the least-squares ``"plane"`` before tapering.

    Returns
    -------
    k_rad_per_m, power
        Mean radial wavenumber (rad/m) and mean power spectral density (nT^2 m^2) of each
        nonempty bin. The density is normalized so that a field's variance is the sum of
        ``power`` over all wavenumbers divided by the grid area, and the taper's loss of power
        is undone by dividing by the mean squared taper weight.
    """
    grid = _checked_grid(values, dx_m, dy_m)
    ny, nx = grid.shape
    weights = _taper_weights(grid.shape, taper, tukey_alpha)
    field = _detrended(grid, detrend) * weights
    power = np.abs(np.fft.rfft2(field)) ** 2 * dx_m * dy_m / (grid.size * np.mean(weights**2))
    k = wavenumber_grid(grid.shape, dx_m, dy_m)
    # An interior rfft column stands for both k and -k of the full plane; the kx = 0 and, for
    # even nx, the Nyquist columns hold their own mirror images, so they count once.
    multiplicity = np.full(k.shape, 2.0)
    multiplicity[:, 0] = 1.0
    if nx % 2 == 0:
        multiplicity[:, -1] = 1.0
    lengths = (nx * dx_m, ny * dy_m)
    k_low = 2.0 * np.pi / max(lengths)
    k_high = np.pi / max(dx_m, dy_m)
    if n_bins is None:
        n_bins = max(1, math.ceil((k_high - k_low) / (2.0 * np.pi / min(lengths))))
    elif isinstance(n_bins, bool) or not isinstance(n_bins, int | np.integer) or n_bins < 1:
        raise CoopnavError(f"radial spectrum: n_bins must be a positive integer, got {n_bins!r}")
    edges = np.linspace(k_low, k_high, n_bins + 1)
    index = np.searchsorted(edges, k.ravel(), side="right") - 1
    index[k.ravel() == k_high] = n_bins - 1
    inside = (index >= 0) & (index < n_bins)
    w = multiplicity.ravel()[inside]
    counts = np.bincount(index[inside], weights=w, minlength=n_bins)
    k_sum = np.bincount(index[inside], weights=w * k.ravel()[inside], minlength=n_bins)
    p_sum = np.bincount(index[inside], weights=w * power.ravel()[inside], minlength=n_bins)
    filled = counts > 0
    return k_sum[filled] / counts[filled], p_sum[filled] / counts[filled]


def fit_crustal_spectrum(
    k: ArrayLike,
    power: ArrayLike,
    k_min: float | None = None,
    k_max: float | None = None,
) -> tuple[float, float, float]:
    """Fit ``log P = c - beta log k - 2 k h`` to a radial spectrum by linear least squares.

    The model is a fractal magnetization (slope ``beta``) seen through sources at an effective
    depth ``h`` below the observation level (Spector and Grant, 1970; Maus and Dimri, 1994).

    Parameters
    ----------
    k, power
        Radial wavenumbers (rad/m) and power, as returned by :func:`radial_power_spectrum`.
    k_min, k_max
        Optional wavenumber range (rad/m) of the fit; bins outside are left out, as are bins
        with zero or non-finite power.

    Returns
    -------
    beta, depth_m, log_amplitude
        Spectral slope, effective source depth in metres below the grid's altitude, and the
        constant ``c`` (natural log of power in the units of ``power``).

    Raises
    ------
    CoopnavError
        If fewer than four usable bins remain, or the inputs are not matching 1-D arrays.
    """
    k_arr = np.asarray(k, dtype=float)
    p_arr = np.asarray(power, dtype=float)
    if k_arr.ndim != 1 or k_arr.shape != p_arr.shape:
        raise CoopnavError(
            f"spectrum fit: k and power must be 1-D arrays of one length, got shapes "
            f"{k_arr.shape} and {p_arr.shape}"
        )
    use = np.isfinite(k_arr) & np.isfinite(p_arr) & (k_arr > 0) & (p_arr > 0)
    if k_min is not None:
        use &= k_arr >= k_min
    if k_max is not None:
        use &= k_arr <= k_max
    if use.sum() <= CRUSTAL_MODEL_PARAMETERS:
        raise CoopnavError(
            f"spectrum fit: {int(use.sum())} usable bins in the wavenumber range; the model "
            f"needs more than {CRUSTAL_MODEL_PARAMETERS}"
        )
    k_fit = k_arr[use]
    # Scaling the depth column to order one keeps the design matrix well conditioned.
    k_scale = float(k_fit.max())
    design = np.column_stack([np.ones(k_fit.size), -np.log(k_fit), -2.0 * k_fit / k_scale])
    coef, *_ = np.linalg.lstsq(design, np.log(p_arr[use]), rcond=None)
    return float(coef[1]), float(coef[2] / k_scale), float(coef[0])


def _checked_grid(values: ArrayLike, dx_m: float, dy_m: float) -> NDArray[np.float64]:
    grid = np.asarray(values, dtype=float)
    if grid.ndim != 2 or min(grid.shape) < 2:
        raise CoopnavError(f"radial spectrum: need a 2-D grid of at least 2 x 2, got {grid.shape}")
    if not np.isfinite(grid).all():
        raise CoopnavError(
            "radial spectrum: the grid has NaN or infinite values; fill holes first "
            "(MagneticMap.fill_nan)"
        )
    for name, step in (("dx_m", dx_m), ("dy_m", dy_m)):
        if not (np.isfinite(step) and step > 0):
            raise CoopnavError(
                f"radial spectrum: {name} must be a finite spacing > 0 m, got {step}"
            )
    return grid


def _taper_weights(shape: tuple[int, int], taper: str, tukey_alpha: float) -> NDArray[np.float64]:
    # scipy.signal takes most of a second to import; only a tapered spectrum needs it.
    from scipy.signal import windows

    ny, nx = shape
    if taper == "none":
        return np.ones(shape)
    if taper == "hann":
        return np.outer(windows.hann(ny), windows.hann(nx))
    if taper == "tukey":
        if not (np.isfinite(tukey_alpha) and 0.0 <= tukey_alpha <= 1.0):
            raise CoopnavError(f"radial spectrum: tukey_alpha must be in [0, 1], got {tukey_alpha}")
        return np.outer(windows.tukey(ny, tukey_alpha), windows.tukey(nx, tukey_alpha))
    raise CoopnavError(f"radial spectrum: taper {taper!r} unknown; use none, hann or tukey")


def _detrended(grid: NDArray[np.float64], detrend: str) -> NDArray[np.float64]:
    if detrend == "mean":
        return grid - grid.mean()
    if detrend == "plane":
        iy, ix = np.indices(grid.shape, dtype=float)
        design = np.column_stack([np.ones(grid.size), ix.ravel(), iy.ravel()])
        coef, *_ = np.linalg.lstsq(design, grid.ravel(), rcond=None)
        return grid - (design @ coef).reshape(grid.shape)
    raise CoopnavError(f"radial spectrum: detrend {detrend!r} unknown; use mean or plane")
