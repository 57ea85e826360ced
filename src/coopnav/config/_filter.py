"""The cooperative filters' section: the CRL EKF and the CML particle filter."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator

from coopnav.config._section import Section

#: Most particles per filter: 100 times the paper's 10,000, a few GB over a group of eight.
MAX_PARTICLES = 1_000_000


def filter_choices(key: str) -> tuple[str, ...]:
    """The names ``filter.<key>`` accepts (``resampling``, ``likelihood``, ``backend``): the
    keys of the estimators' registries, the one place each choice is listed."""
    # Imported here: the estimators import the config.
    from coopnav.estimation.backends import BACKENDS
    from coopnav.estimation.likelihoods import LIKELIHOODS
    from coopnav.estimation.resampling import RESAMPLERS

    registries: dict[str, dict[str, Any]] = {
        "resampling": RESAMPLERS, "likelihood": LIKELIHOODS, "backend": BACKENDS}
    return tuple(registries[key])


def _list_choices(schema: dict[str, Any], key: str) -> None:
    schema["enum"] = list(filter_choices(key))


class FilterConfig(Section):
    """Settings of the cooperative filters (CRL EKF and CML particle filter; docs/method.md
    section 4).

    The tuning the paper leaves open is explicit here, never hidden in code; the defaults and
    the measurements behind them are documented in docs/tuning.md.
    """

    particles: int = Field(10000, ge=1, le=MAX_PARTICLES,
                           description="particles per filter (paper: 10,000)")
    mode: Literal["per-vehicle", "tracked"] = Field(
        "per-vehicle", description="per-vehicle: every UAV runs its filters (the paper); "
        "tracked: only the tracked UAV does, the others are placed by relative positions"
    )
    likelihood_sigma_scale: float = Field(
        1.0, gt=0, description="likelihood sigma as a multiple of sensors.sigma_mag_nt"
    )
    process_noise_scale: float = Field(
        2.0, gt=0, description="particle propagation noise as a multiple of the odometry "
        "noise: 2 with the odometry's biases estimated; the paper preset's 10, the authors', "
        "covers the biases when they are not (docs/tuning.md)"
    )
    gamma_sigma_deg: float | None = Field(
        None, ge=0, description="random-walk sigma of the group rotation gamma per radio "
        "step; none: from the growth of the EKF's rotation variance (docs/method.md section 4)"
    )
    gamma_walk: Literal["ekf", "error"] = Field(
        "error", description="with gamma_sigma_deg none: gamma's walk from the growth of the "
        "rotation variance of the EKF's own covariance (ekf) or of a covariance analysis of "
        "its actual error, the odometry's turn-on biases included (error; docs/method.md "
        "section 4)"
    )
    resampling: str = Field(
        "systematic", description="resampling scheme (coopnav.estimation.resampling)",
        json_schema_extra=lambda schema: _list_choices(schema, "resampling"),
    )
    resample_threshold: float = Field(
        0.5, gt=0, le=1, description="resample when ESS < threshold * particles"
    )
    jitter_m: float = Field(0.0, ge=0, description="position jitter after resampling")
    ekf_noise: Literal["authors", "consistent"] = Field(
        "consistent", description="CRL EKF noise model: the authors' Q and R (reproduce the "
        "paper's distance errors) or the sensors' own noise (a consistent filter)"
    )
    ekf_process_noise_scale: float = Field(
        1.0, gt=0, description="with ekf_noise = consistent: EKF odometry noise as a multiple "
        "of the sensors' sigmas"
    )
    initial_sigma_heading_deg: float = Field(
        0.1, ge=0, description="heading uncertainty at GNSS loss"
    )
    range_gate_probability: float | None = Field(
        None, gt=0, lt=1, description="EKF innovation gate: a range beyond this chi-square "
        "(1 dof) quantile is rejected; none: every range is used (the paper)"
    )
    likelihood: str = Field(
        "gaussian", description="magnetic likelihood of the particle filter: gaussian (the "
        "paper) or the heavy-tailed student-t (robust to outliers and map error); "
        "coopnav.estimation.likelihoods",
        json_schema_extra=lambda schema: _list_choices(schema, "likelihood"),
    )
    likelihood_dof: float = Field(
        4.0, gt=0, description="with likelihood = student-t: its degrees of freedom"
    )
    backend: str = Field(
        "numba", description="where the particle filter's loops run: numba (compiled) or "
        "numpy (the same numbers within 1e-9, slower; for trying a model out)",
        json_schema_extra=lambda schema: _list_choices(schema, "backend"),
    )
    odometry_biases: Literal["none", "estimated"] = Field(
        "estimated", description="the odometry's turn-on speed and yaw-rate biases: none (the "
        "paper: the process noise covers them) or estimated, each particle carrying its own, "
        "drawn from the sensors' bias prior (sensors.bias_fraction; docs/method.md section 4)",
        json_schema_extra={"earlier": "none"})
    odometry_bias_walk: float = Field(
        0.1, ge=0, le=10, description="with odometry_biases = estimated: each bias's random "
        "walk over an hour, as a fraction of its prior std")
    wide_noise_share: float = Field(
        0.1, ge=0, lt=1, description="share of the particles that move, at any time, with "
        "the wide process noise (wide_noise_scale) in place of process_noise_scale, each "
        "switching between the two as a Markov chain, so the weights find which the "
        "readings support: an error the filter is not told of (docs/method.md section 4); "
        "0: one noise (the paper)",
        json_schema_extra={"earlier": 0.0})
    wide_noise_scale: float = Field(
        10.0, gt=0, description="with wide_noise_share > 0: the wide process noise as a "
        "multiple of the odometry noise")
    wide_noise_dwell_s: float = Field(
        300.0, gt=0, description="with wide_noise_share > 0: how long a particle stays with "
        "the wide noise on average, s")
    offsets: Literal["none", "estimated"] = Field(
        "none", description="magnetic offsets of the readings (magnetometer bias and drift, "
        "map error): none (the paper) or estimated per UAV in the particle filter, "
        "Rao-Blackwellized (docs/method.md section 9)")
    offset_sigma_nt: float = Field(
        30.0, ge=0, le=1e5, description="with offsets = estimated: prior std of each UAV's "
        "own magnetometer offset, nT")
    offset_common_sigma_nt: float = Field(
        30.0, ge=0, le=1e5, description="with offsets = estimated: prior std of the group's "
        "common offset (the map's level), nT")
    offset_walk_nt: float = Field(
        0.005, ge=0, le=1e3, description="with offsets = estimated: random-walk density of "
        "each UAV's own offset (drift), nT/sqrt(s)")
    offset_drift_ntps: float = Field(
        0.01, ge=0, le=1e3, description="with offsets = estimated: prior std of the group's "
        "common drift rate, nT/s; 0: no drift state")
    offset_map_fraction: float = Field(
        1.0, gt=0, le=10, description="with offsets = estimated: the map part's std as a "
        "fraction of map.error_std_nt (docs/tuning.md)")
    offset_map_model: Literal["fogm", "gm2"] = Field(
        "fogm", description="with offsets = estimated and map.error_std_nt > 0: the map "
        "error's process along a track, first-order (fogm) or second-order (gm2) Gauss-Markov "
        "(docs/method.md section 9)")
    offset_common_walk_nt: float = Field(
        0.005, ge=0, le=1e3, description="with offsets = estimated: random-walk density of "
        "the common offset, nT/sqrt(s)")

    @field_validator("resampling", "likelihood", "backend")
    @classmethod
    def _known_choice(cls, value: str, info: ValidationInfo) -> str:
        choices = filter_choices(str(info.field_name))
        if value not in choices:
            raise ValueError(f"choose one of {', '.join(choices)}")
        return value
