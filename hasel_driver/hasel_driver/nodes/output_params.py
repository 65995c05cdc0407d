"""The output stage's ROS parameters, shared by the real driver and the simulated plant.

Beside :mod:`.rig_topics` (the shared topics and QoS): one table of the output
guard's parameters, so that the driver and the sim node declare them with the
same names, defaults, ranges and descriptions, and build their
:class:`~hasel_driver.safety.GuardConfig` the same way. Also the helper that
declares a parameter table with typed, ranged descriptors (used by both nodes
and re-exported by ``hasel_sim.nodes.ros_params``).

A table maps ``name -> (default, description, (min, max) or None, read_only)``.
A default of ``list`` declares a string array (empty unless overridden); a
non-empty list of floats declares a double array.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from ..safety import GuardConfig

__all__ = ["GUARD_PARAMETERS", "GUARD_PARAMS", "declare_table", "descriptor",
           "guard_config_from"]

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
                              "/hasel/voltage_command", None, False),
}
#: Their names: a parameter change touching one of these reconfigures the guard.
GUARD_PARAMS = tuple(GUARD_PARAMETERS)


def guard_config_from(values: dict) -> GuardConfig:
    """GuardConfig from parameter values (raises ValueError when inconsistent)."""
    kw = {k: values[k] for k in GUARD_PARAMS}
    if kw["discharge_ramp_v_per_s"] == 0.0:
        kw["discharge_ramp_v_per_s"] = None
    return GuardConfig(**kw)


def descriptor(name, default, description, rng, read_only) -> ParameterDescriptor:
    """A typed ParameterDescriptor with the range ``rng`` (ints and floats); the node
    parameters of the driver, the sim and the controller all use it."""
    d = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if isinstance(default, list) and default and all(
            isinstance(v, float) for v in default):
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    elif default is list or isinstance(default, list):
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    elif isinstance(default, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        d.type = ParameterType.PARAMETER_INTEGER
        if rng:
            d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=1)]
    elif isinstance(default, float):
        d.type = ParameterType.PARAMETER_DOUBLE
        if rng:
            d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                         to_value=float(rng[1]), step=0.0)]
    else:
        d.type = ParameterType.PARAMETER_STRING
    return d


def declare_table(node, table: dict) -> dict:
    """Declare every parameter of ``table`` on ``node``; return ``{name: value}``."""
    values = {}
    for name, (default, desc, rng, ro) in table.items():
        d = descriptor(name, default, desc, rng, ro)
        if d.type == ParameterType.PARAMETER_STRING_ARRAY:
            value = node.declare_parameter(name, Parameter.Type.STRING_ARRAY, d).value
            values[name] = list(value) if value is not None else []
        else:
            values[name] = node.declare_parameter(name, default, d).value
    return values
