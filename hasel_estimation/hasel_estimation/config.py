"""Estimator settings: one table of names, defaults, ranges, units and meanings.

The table :data:`PARAMETERS` is the single source: :class:`EstimatorConfig`
validates against it, and the estimator node declares its ROS parameters
(descriptors with ranges) from it. Defaults are discussed in docs/estimation.md.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

#: prediction schemes (see docs/estimation.md, "The filter"): "fast" runs the filter on the
#: fast path's reduced model (hasel_model.fast); the others on the full model
PREDICTIONS = ("fast", "fitted_dg", "exponential_euler")

#: name -> (default, lower, upper, unit, description); bools and strings have no range
PARAMETERS: dict[str, tuple] = {
    "dt_s": (1e-3, 1e-5, 0.1, "s",
             "nominal sample period; one prediction step per sample (gaps are filled with "
             "whole steps)"),
    "tip_std_m": (1e-5, 1e-8, 1e-2, "m",
                  "laser tip-position noise, one standard deviation"),
    "voltage_std_v": (5.0, 0.0, 1e3, "V",
                      "voltage-monitor noise, one standard deviation; enters as input noise "
                      "of the prediction"),
    "current_std_a": (10.0, 1e-12, 1e6, "A",
                      "current-monitor noise, one standard deviation (only with use_current)"),
    "use_current": (False, None, None, "",
                    "update on the current monitor too (off: the model's current is in kA, "
                    "see docs/estimation.md)"),
    "torque_noise_nm_rt_s": (2e-5, 0.0, 1.0, "N*m*sqrt(s)",
                             "white torque noise on each link independently (spectral "
                             "density, sqrt); lets the links differ from the model"),
    "estimate_disturbance": (True, None, None, "",
                             "estimate a common torque disturbance d_u on every link as a "
                             "random-walk state (the paper's unactuated disturbance)"),
    "disturbance_rate_nm_per_rt_s": (0.02, 0.0, 100.0, "N*m/sqrt(s)",
                                     "random-walk intensity of d_u (how fast it may change)"),
    "flux_noise_wb_per_rt_s": (1.0, 0.0, 1e6, "Wb/sqrt(s)",
                               "random-walk intensity of each drift flux phi_i (model error "
                               "of the drift)"),
    "initial_theta_std_rad": (0.05, 0.0, 1.0, "rad",
                              "initial standard deviation of each theta_i"),
    "initial_link_correlation": (0.99, 0.0, 0.999, "1",
                                 "prior correlation between the links' theta_i (and phi_i): "
                                 "the identical-link prior (one tip cannot tell them apart)"),
    "initial_phi_std_wb": (2e4, 0.0, 1e7, "Wb",
                           "initial standard deviation of each phi_i"),
    "initial_disturbance_std_nm": (0.01, 0.0, 1.0, "N*m",
                                   "initial standard deviation of d_u"),
    "gate_probability": (0.999, 0.5, 0.999999, "1",
                         "chi-square gate on each innovation: a sample whose normalised "
                         "innovation squared exceeds this quantile is rejected as an outlier"),
    "nis_window": (200, 10, 100000, "samples",
                   "window of the divergence test on the normalised innovations"),
    "nis_probability": (0.99999, 0.5, 0.9999999999, "1",
                        "divergence is flagged when the windowed NIS sum exceeds this "
                        "chi-square quantile"),
    "max_consecutive_rejections": (10, 1, 100000, "samples",
                                   "this many rejected tip samples in a row count as "
                                   "divergence: the covariance is re-inflated and the next "
                                   "sample is accepted"),
    "reacquire_after_rejections": (3, 1, 100000, "samples",
                                   "this many rejected tip samples in a row whose innovations "
                                   "share one sign are a real fast transient, not glitches: "
                                   "the filter re-acquires from the measured tip at once"),
    "max_gap_steps": (200, 1, 100000, "steps",
                      "longest gap between samples filled by prediction; longer gaps are "
                      "predicted over this many steps and flagged"),
    "linearization_reuse_steps": (10, 1, 1000, "steps",
                                  "prediction 'fast': one ZOH discretisation of the covariance "
                                  "serves up to this many steps while the operating point stays "
                                  "within 0.2 mrad and 25 V (V_C) of it; 1 = a new one every step"),
    "prediction": ("fast", None, None, "",
                   "prediction: 'fast' (filter on the fast path's reduced model, hasel_model.fast: "
                   "compiled TR-BDF2 mean, 3n+1 states; fits 1 kHz), 'fitted_dg' (full 5n "
                   "state, the model's discrete-gradient integrator) or 'exponential_euler' "
                   "(full state, one linearised exact step)"),
}


class ConfigError(ValueError):
    """An estimator setting is of the wrong type or out of its allowed range."""


@dataclasses.dataclass(frozen=True)
class EstimatorConfig:
    """Validated estimator settings (see :data:`PARAMETERS` for meaning and units)."""

    dt_s: float = PARAMETERS["dt_s"][0]
    tip_std_m: float = PARAMETERS["tip_std_m"][0]
    voltage_std_v: float = PARAMETERS["voltage_std_v"][0]
    current_std_a: float = PARAMETERS["current_std_a"][0]
    use_current: bool = PARAMETERS["use_current"][0]
    torque_noise_nm_rt_s: float = PARAMETERS["torque_noise_nm_rt_s"][0]
    estimate_disturbance: bool = PARAMETERS["estimate_disturbance"][0]
    disturbance_rate_nm_per_rt_s: float = PARAMETERS["disturbance_rate_nm_per_rt_s"][0]
    flux_noise_wb_per_rt_s: float = PARAMETERS["flux_noise_wb_per_rt_s"][0]
    initial_theta_std_rad: float = PARAMETERS["initial_theta_std_rad"][0]
    initial_link_correlation: float = PARAMETERS["initial_link_correlation"][0]
    initial_phi_std_wb: float = PARAMETERS["initial_phi_std_wb"][0]
    initial_disturbance_std_nm: float = PARAMETERS["initial_disturbance_std_nm"][0]
    gate_probability: float = PARAMETERS["gate_probability"][0]
    nis_window: int = PARAMETERS["nis_window"][0]
    nis_probability: float = PARAMETERS["nis_probability"][0]
    max_consecutive_rejections: int = PARAMETERS["max_consecutive_rejections"][0]
    reacquire_after_rejections: int = PARAMETERS["reacquire_after_rejections"][0]
    max_gap_steps: int = PARAMETERS["max_gap_steps"][0]
    linearization_reuse_steps: int = PARAMETERS["linearization_reuse_steps"][0]
    prediction: str = PARAMETERS["prediction"][0]

    def __post_init__(self):
        for name, value in dataclasses.asdict(self).items():
            object.__setattr__(self, name, check_value(name, value))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EstimatorConfig:
        """Settings from a mapping; unknown keys raise :class:`ConfigError`."""
        unknown = set(data) - set(PARAMETERS)
        if unknown:
            raise ConfigError(f"unknown estimator setting(s) {sorted(unknown)}; allowed: "
                              f"{sorted(PARAMETERS)}")
        return cls(**dict(data))

    def replace(self, **changes) -> EstimatorConfig:
        """A validated copy with some settings changed."""
        return self.from_dict({**dataclasses.asdict(self), **changes})

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def check_value(name: str, value: Any):
    """Validate one setting against :data:`PARAMETERS`; return it in its proper type.

    Raises
    ------
    ConfigError
        With a message naming the setting, the value and what is allowed.
    """
    if name not in PARAMETERS:
        raise ConfigError(f"unknown estimator setting {name!r}; allowed: {sorted(PARAMETERS)}")
    default, lo, hi, unit, _doc = PARAMETERS[name]
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return bool(value)
    if isinstance(default, str):
        if name == "prediction" and value not in PREDICTIONS:
            raise ConfigError(f"prediction must be one of {list(PREDICTIONS)}, got {value!r}")
        return str(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"{name} must be an integer in [{lo}, {hi}] {unit}, got {value!r}")
        v: int | float = int(value)
    else:
        if isinstance(value, bool):
            raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}] {unit}, got {value!r}")
        try:
            v = float(value)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}] {unit}, "
                              f"got {value!r}") from exc
        if not np.isfinite(v):
            raise ConfigError(f"{name} must be finite, got {value!r}")
    if not (lo <= v <= hi):
        raise ConfigError(f"{name} = {v:g} {unit} is out of range: allowed [{lo:g}, {hi:g}] {unit}")
    return v
