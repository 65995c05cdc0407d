"""The output stage's ROS parameters, shared by the real driver and the simulated plant.

One table of the output guard's parameters, so that the driver and the sim node
declare them with the same names, defaults, ranges and descriptions, and build
their :class:`~hasel_driver.safety.GuardConfig` the same way. The table format
and the declaration helper are the graph's (:mod:`hasel_ros.params`); the shared
topics and QoS are :mod:`hasel_ros.names` and :mod:`hasel_ros.qos`.
"""
from __future__ import annotations

from hasel_ros import names

from ..safety import GuardConfig

__all__ = ["GUARD_PARAMETERS", "GUARD_PARAMS", "guard_config_from"]

#: The output guard's parameters. Changeable at run time: both nodes validate a change
#: through GuardConfig (and the driver refuses it while armed).
GUARD_PARAMETERS = {
    "voltage_limit_v": (10_000.0, "absolute output voltage limit, V (<= amplifier_range_v)",
                        (0.0, 100_000.0), False),
    "amplifier_range_v": (10_000.0, "amplifier output range, V (Trek 610E: 10 kV)",
                          (0.0, 100_000.0), False),
    "slew_limit_v_per_s": (100_000.0, "configured slew-rate limit, V/s", (0.0, 1e9), False),
    "current_limit_a": (2e-3, "amplifier current limit, A (Trek 610E: 2 mA); with "
                        "load_capacitance_f it bounds the slew rate", (0.0, 1.0), False),
    "load_capacitance_f": (10e-9, "actuator capacitance (upper bound), F", (0.0, 1e-3), False),
    "watchdog_timeout_s": (0.5, "armed, after the first valid command: no valid command for "
                           "longer than this -> ramp to 0 V and fault, s (docs/driver.md: 0.5 s "
                           "from gaps measured under plain ros2 run)", (0.001, 10.0), False),
    "discharge_ramp_v_per_s": (0.0, "ramp rate to 0 V on disarm/fault, V/s; 0 = the effective "
                               "slew rate", (0.0, 1e9), False),
    "single_publisher_only": (False, "reject commands while more than one publisher is seen on "
                              f"{names.VOLTAGE_COMMAND}", None, False),
}
#: Their names: a parameter change touching one of these reconfigures the guard.
GUARD_PARAMS = tuple(GUARD_PARAMETERS)


def guard_config_from(values: dict) -> GuardConfig:
    """GuardConfig from parameter values (raises ValueError when inconsistent)."""
    kw = {k: values[k] for k in GUARD_PARAMS}
    if kw["discharge_ramp_v_per_s"] == 0.0:
        kw["discharge_ramp_v_per_s"] = None
    return GuardConfig(**kw)

