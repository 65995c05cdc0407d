"""Parameter declaration from one table format, for every node of the graph.

A table maps ``name -> (default, description, (min, max) or None, read_only)``:

* a ``bool``, ``int``, ``float`` or ``str`` default declares that type (ints and
  floats with the range, if one is given);
* a non-empty list of floats declares a double array;
* ``list`` (the type) or ``[]`` declares a string array whose value is empty
  unless overridden.

Two things rclpy does not do by itself, both needed by a ROS user:

* **Every declared parameter has a value.** rclpy infers the type of ``[]`` as
  a byte array, so an empty string array can only be declared by type, and it
  then stays unset (``PARAMETER_NOT_SET``): ``ros2 param dump`` of such a node
  printed ``ros__parameters: {}``. :func:`declare_table` gives it the value
  ``[]`` (written the way rclpy's own setter stores a value, since the public
  setter refuses read-only parameters).
* **Integers are accepted where a double is declared** (``ros2 param set ...
  K_b_tilde 12000``, ``K_b_tilde: 10`` in a params file): an integer (array)
  for a double (array) parameter is converted, at declaration (the override)
  and on every later set (a pre-set callback), instead of being refused as the
  wrong type.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

__all__ = ["descriptor", "declare_table", "coerce_numeric"]

_DOUBLE_OF = {Parameter.Type.INTEGER: Parameter.Type.DOUBLE,
              Parameter.Type.INTEGER_ARRAY: Parameter.Type.DOUBLE_ARRAY}
_SLOT = "_hasel_declared_types"   # node attribute: name -> declared ParameterType (int)


def descriptor(name, default, description, rng, read_only) -> ParameterDescriptor:
    """A typed ParameterDescriptor with the range ``rng`` (ints and floats)."""
    d = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if isinstance(default, list) and default and all(isinstance(v, float) for v in default):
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


def coerce_numeric(param: Parameter, declared_type: int) -> Parameter:
    """``param`` with an integer (array) value turned into the double (array) that
    ``declared_type`` asks for; any other parameter unchanged."""
    target = _DOUBLE_OF.get(param.type_)
    if target is None or target.value != declared_type:
        return param
    value = param.value
    value = float(value) if target == Parameter.Type.DOUBLE else [float(v) for v in value]
    return Parameter(param.name, target, value)


def _pre_set(node):
    def callback(params):
        types = getattr(node, _SLOT)
        return [coerce_numeric(p, types[p.name]) if p.name in types else p for p in params]
    return callback


def declare_table(node, table: dict) -> dict:
    """Declare every parameter of ``table`` on ``node``; return ``{name: value}``.

    Every parameter gets a value (an unset string array becomes ``[]``), and an
    integer given for a double parameter is accepted (module docstring).
    """
    if not hasattr(node, _SLOT):
        setattr(node, _SLOT, {})
        node.add_pre_set_parameters_callback(_pre_set(node))
    types = getattr(node, _SLOT)
    overrides = node._parameter_overrides     # rclpy keeps no public accessor
    values = {}
    for name, (default, desc, rng, ro) in table.items():
        d = descriptor(name, default, desc, rng, ro)
        types[name] = d.type
        if name in overrides:
            overrides[name] = coerce_numeric(overrides[name], d.type)
        if d.type == ParameterType.PARAMETER_STRING_ARRAY:
            param = node.declare_parameter(name, Parameter.Type.STRING_ARRAY, d)
            if param.value is None:
                # what rclpy's setter stores; set_parameters would refuse a read-only one
                node._parameters[name] = Parameter(name, Parameter.Type.STRING_ARRAY, [])
            values[name] = list(node.get_parameter(name).value)
        else:
            values[name] = node.declare_parameter(name, default, d).value
    return values
