"""The graph's topic and service names and their types. Imports no ROS.

Names are **relative** (``hasel/measurement``), so that a node started in a
namespace (``--ros-args -r __ns:=/rig2``, launch ``namespace=``) publishes and
subscribes ``/rig2/hasel/measurement``: a namespace isolates a rig. In the
default namespace ``/`` they resolve to the absolute names the graph has always
used (``/hasel/measurement``), so bags and tools see the same names as before.

``/clock`` stays absolute: ROS nodes under ``use_sim_time`` listen on
``/clock`` whatever their namespace (a per-rig sim clock would be remapped by
hand, ``-r /clock:=/rig2/clock``, on every node of that rig).

For code outside a node (bag readers, benchmarks, tests) :func:`absolute`
gives the name a node in a namespace resolves; :data:`DEFAULT_TOPICS` holds
the absolute names in the default namespace.
"""
from __future__ import annotations

__all__ = [
    "MEASUREMENT", "VOLTAGE_COMMAND", "STATE_ESTIMATE", "GROUND_TRUTH", "CONTROLLER_STATUS",
    "OUTPUT_STATUS", "DISTURBANCE", "RECORDER_READY", "DIAGNOSTICS", "CLOCK",
    "OUTPUT_ARM", "OUTPUT_ESTOP", "OUTPUT_RESET", "SET_TIP_POSITION",
    "TOPIC_TYPES", "SERVICE_TYPES", "READY_TYPE", "DEFAULT_TOPICS", "DEFAULT_RECORDED",
    "absolute", "resolve_topics",
]

# --- topics (relative: resolved in the node's namespace)
#: RigMeasurement from the output stage (sim or driver), at the sensor rate
MEASUREMENT = "hasel/measurement"
#: VoltageCommand from the controller (or a player) to the output stage
VOLTAGE_COMMAND = "hasel/voltage_command"
#: StateEstimate from the estimator (EKF or the sim's truth stand-in)
STATE_ESTIMATE = "hasel/state_estimate"
#: StateEstimate with the sim's true state (sim only)
GROUND_TRUTH = "hasel/sim/ground_truth"
#: ControllerStatus (mode, reason, error, integral state)
CONTROLLER_STATUS = "hasel/controller/status"
#: OutputStatus of the output stage (armed, faulted, voltage)
OUTPUT_STATUS = "hasel/output/status"
#: Disturbance applied by the sim (sim only)
DISTURBANCE = "hasel/sim/disturbance"
#: std_msgs/Bool, transient local: the recorder's ready flag (the lock-step startup gate)
RECORDER_READY = "hasel/recorder/ready"
#: diagnostic_msgs/DiagnosticArray: every node's status, about once a second
#: (hasel_ros.diagnostics). Relative, so a namespaced rig has its own; in the default
#: namespace it is the ROS convention's /diagnostics (rqt_robot_monitor, Foxglove).
DIAGNOSTICS = "diagnostics"
#: rosgraph_msgs/Clock: absolute (module docstring)
CLOCK = "/clock"

# --- services (relative)
OUTPUT_ARM = "hasel/output/arm"
OUTPUT_ESTOP = "hasel/output/estop"
OUTPUT_RESET = "hasel/output/reset"
SET_TIP_POSITION = "hasel/controller/set_tip_position"

#: The graph's topics (docs/architecture.md) -> message type.
TOPIC_TYPES = {
    MEASUREMENT: "hasel_interfaces/msg/RigMeasurement",
    VOLTAGE_COMMAND: "hasel_interfaces/msg/VoltageCommand",
    STATE_ESTIMATE: "hasel_interfaces/msg/StateEstimate",
    GROUND_TRUTH: "hasel_interfaces/msg/StateEstimate",
    CONTROLLER_STATUS: "hasel_interfaces/msg/ControllerStatus",
    OUTPUT_STATUS: "hasel_interfaces/msg/OutputStatus",
    DISTURBANCE: "hasel_interfaces/msg/Disturbance",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    CLOCK: "rosgraph_msgs/msg/Clock",
}
#: The type of every ready flag (:data:`RECORDER_READY`); not a recorded graph topic.
READY_TYPE = "std_msgs/msg/Bool"

#: service -> service type
SERVICE_TYPES = {
    OUTPUT_ARM: "std_srvs/srv/Trigger",
    OUTPUT_ESTOP: "std_srvs/srv/Trigger",
    OUTPUT_RESET: "std_srvs/srv/Trigger",
    SET_TIP_POSITION: "hasel_interfaces/srv/SetTipPosition",
}


def absolute(name: str, namespace: str = "/") -> str:
    """The fully qualified name ``name`` resolves to for a node in ``namespace``.

    An absolute name is returned unchanged; a relative one is joined to the
    namespace (``absolute("hasel/measurement", "/rig2")`` is
    ``/rig2/hasel/measurement``).

    Raises
    ------
    ValueError
        For an empty name, a private (``~``) name, or a namespace that is not absolute.
    """
    name = str(name).strip()
    if not name or name.startswith("~"):
        raise ValueError(f"name {name!r}: expected a relative or absolute topic/service name")
    if name.startswith("/"):
        return name
    if not str(namespace).startswith("/"):
        raise ValueError(f"namespace {namespace!r} must be absolute (start with '/')")
    ns = str(namespace).rstrip("/")
    return f"{ns}/{name}"


#: absolute name in the default namespace -> message type (bag readers, tools)
DEFAULT_TOPICS = {absolute(t): kind for t, kind in TOPIC_TYPES.items()}
#: recorded by default: every graph topic but /clock (the stamps carry sim time); relative
DEFAULT_RECORDED = [t for t in TOPIC_TYPES if t != CLOCK]


def resolve_topics(entries) -> dict:
    """``{topic: msgtype}`` from entries ``name`` (a known graph topic, relative
    or absolute in the default namespace) or ``name=pkg/msg/Type`` (any topic).

    The topics are returned as given (relative ones are resolved later by the
    node, in its namespace).

    Raises
    ------
    ValueError
        For an unknown topic without a type, a malformed type, or a duplicate.
    """
    out = {}
    for entry in entries:
        entry = str(entry).strip()
        if not entry:
            continue
        topic, sep, msgtype = entry.partition("=")
        topic = topic.strip()
        if not topic or topic.startswith("~"):
            raise ValueError(f"topic {topic!r} must be a relative or absolute name")
        if not sep:
            known = TOPIC_TYPES if not topic.startswith("/") else DEFAULT_TOPICS
            if topic not in known:
                raise ValueError(f"unknown topic {topic!r}: give its type as "
                                 f"'{topic}=pkg/msg/Type'; known: {sorted(known)}")
            msgtype = known[topic]
        msgtype = msgtype.strip()
        if msgtype.count("/") != 2 or msgtype.split("/")[1] != "msg":
            raise ValueError(f"message type {msgtype!r} must look like 'pkg/msg/Type'")
        if topic in out:
            raise ValueError(f"topic {topic!r} listed twice")
        out[topic] = msgtype
    if not out:
        raise ValueError("no topics to record")
    return out
