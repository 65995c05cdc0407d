"""The estimator node's parameter tables (hasel_ros.params format) and its model."""
from __future__ import annotations

from hasel_ros import qos
from hasel_ros.model_params import MODEL_PARAMETERS, ModelParametersError, load_parameters

from ..config import PARAMETERS
from ..monitor import MonitorConfig

_MON = MonitorConfig()

#: node-only parameters (read-only), hasel_ros.params table format
NODE_PARAMETERS = {
    **MODEL_PARAMETERS,
    "model_file": ("", "deprecated: the old name of parameters_file", None, True),
    "publish_covariance": (False, "also send the full 5n x 5n covariance", None, True),
    "follow_measurement_rate": (True, "set dt_s to the measured interval between measurements "
                                "when they differ by more than 10 %", None, True),
    "measurement_depth": (qos.MEASUREMENT.sub.depth, "measurements queued while the filter "
                          "works; beyond that the oldest are dropped and predicted over "
                          "(hasel_ros.qos.MEASUREMENT)", (1, 10000), True),
    "monitor_window": (_MON.window, "model monitor: accepted tip samples in its sliding window "
                       "(hasel_estimation.monitor)", (10, 1_000_000), True),
    "monitor_warn_z": (_MON.warn_z, "model monitor: two-sided threshold of its NIS, whiteness "
                       "and bias tests, standard deviations", (1.0, 20.0), True),
    "monitor_error_nis_ratio": (_MON.error_nis_ratio, "model monitor: ERROR when the window's "
                                "NIS mean is at least this (expected 1)", (1.0001, 1e6), True),
}
#: the filter's settings in the table format (changeable at run time)
FILTER_PARAMETERS = {
    name: (default, f"{doc} [{unit}]" if unit else doc,
           None if lo is None else (lo, hi), False)
    for name, (default, lo, hi, unit, doc) in PARAMETERS.items()}


def monitor_config(p: dict) -> MonitorConfig:
    """The model monitor's settings from the node's parameters."""
    window = int(p["monitor_window"])
    return MonitorConfig(window=window, min_samples=min(_MON.min_samples, window),
                         warn_z=float(p["monitor_warn_z"]),
                         error_nis_ratio=float(p["monitor_error_nis_ratio"]))


def model_parameters(node, p: dict):
    """The node's model parameters; ``model_file`` is taken for ``parameters_file``."""
    path = p["parameters_file"]
    if p["model_file"]:
        if path and path != p["model_file"]:
            raise ModelParametersError("give parameters_file only (model_file is its old name), "
                                       f"not both: {path!r} and {p['model_file']!r}")
        node.get_logger().warning("model_file is deprecated: use parameters_file")
        path = p["model_file"]
    return load_parameters(p["n_subsystems"], path)
