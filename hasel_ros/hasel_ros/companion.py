"""A companion node whose name follows the main node's under remapping.

A process that needs callbacks on two executors (the controller: its control
loop on the EventsExecutor, which is single-threaded, and its slow setpoint
service on a second thread) needs a second node, since a node belongs to one
executor. Created plainly, that node is renamed by ``-r __node:=ctl2`` as well
(a global rule renames every node of the process: two ``/ctl2`` nodes). The
companion here is built from the main node's *resolved* name and namespace
(``<main>_<suffix>``, ``/ctl2_loop``), ignores the global arguments, and takes
the process's remapping rules except those that rename a node, so topic
remaps and ``__ns`` still apply to it.

Parameter services (issue 27): a companion has **none** unless asked
(``start_parameter_services=True``). A node with parameter services that no
executor spins makes ``ros2 param list`` and ``ros2 param dump`` hang for ever:
ros2cli (ros2param/api ``call_list_parameters``, jazzy) waits up to 5 s for the
services and then spins until the call completes, with no timeout; the
recorder's batched reader is such a node (its subscriptions are emptied by a
take timer, nothing spins it). Without the services ros2cli's wait times out
after 5 s, prints "Wait for service timed out waiting for parameter services
for node ...", and goes on with the other nodes. A companion's only parameter
is ``use_sim_time``, copied from the main node, whose parameters are the
process's: a spun companion (the controller's loop) may still ask for them.
"""
from __future__ import annotations

__all__ = ["companion_cli_args", "make_companion"]

_NAME_RULES = ("__node", "__name")


def _renames_node(rule: str) -> bool:
    lhs = rule.split(":=", 1)[0]
    return lhs.rsplit(":", 1)[-1] in _NAME_RULES


def companion_cli_args(argv) -> list:
    """The ``--ros-args`` remapping rules of ``argv`` that a companion takes: every
    ``-r``/``--remap`` rule but those renaming a node. No ROS import."""
    rules, inside, i = [], False, 0
    argv = list(argv or [])
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            inside = True
        elif arg == "--" and inside:
            inside = False
        elif inside and arg in ("-r", "--remap") and i + 1 < len(argv):
            i += 1
            if not _renames_node(argv[i]):
                rules += ["-r", argv[i]]
        i += 1
    return ["--ros-args", *rules] if rules else []


def make_companion(main, suffix: str, argv, *, start_parameter_services: bool = False,
                   **kwargs):
    """A node named ``<main's name>_<suffix>`` in main's namespace and context, with
    main's ``use_sim_time`` (module docstring); parameter services only with
    ``start_parameter_services=True`` (for a companion an executor spins);
    ``kwargs`` go to ``rclpy.node.Node``."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    sim_time = main.get_parameter("use_sim_time").value
    return Node(f"{main.get_name()}_{suffix}", namespace=main.get_namespace(),
                context=main.context, cli_args=companion_cli_args(argv),
                use_global_arguments=False, start_parameter_services=start_parameter_services,
                parameter_overrides=[Parameter("use_sim_time", value=bool(sim_time))], **kwargs)
