"""`ros2 param list` and `ros2 param dump` answer for every node of every launch file's
graph (issue 27).

ros2cli (ros2param/api ``call_list_parameters``/``call_get_parameters``, jazzy) waits up
to 5 s for a node's parameter services; when they exist it spins until the call
completes, with no timeout. So a node with parameter services that nothing spins (the
recorder's batched reader companion, issue 27) hangs the command for ever, while a node
without parameter services only costs ros2cli its 5 s wait ("Wait for service timed
out ..."), after which it goes on. This test starts the processes of each launch file
(sim.launch.py, whose XML twin starts the same; rig.launch.py with the driver's mock
backend), discovers the nodes with ``get_node_names_and_namespaces`` and, for every
node, does what ros2cli does, with timeouts: wait for ``list_parameters`` (5 s); then
``list_parameters`` and ``get_parameters`` of every listed name must answer.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest
from ros_helpers import RosProcess, ros_context, spin_until

from hasel_bringup.runner import GraphDescription

pytestmark = pytest.mark.graph   # starts ROS processes / an rclpy context (conftest.py, tiers)

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "hasel_bringup" / "config"
#: ros2cli's wait for the parameter services, s
ROS2CLI_WAIT_S = 5.0
#: how long a call may take before it counts as hanging, s (ros2cli waits for ever)
CALL_TIMEOUT_S = 10.0

GRAPHS = {
    # launch file -> (graph YAML with the same nodes and parameter files, overrides,
    #                 the nodes the launch file's processes create)
    "sim.launch.py": ("sim_graph.yaml", [],
                      {"/hasel_recorder", "/hasel_recorder_reader", "/hasel_sim",
                       "/truth_estimator", "/hasel_controller", "/hasel_controller_loop"}),
    "rig.launch.py": ("rig_graph.yaml", ["driver.backend=mock"],
                      {"/hasel_recorder", "/hasel_recorder_reader", "/hasel_driver",
                       "/hasel_estimator", "/hasel_controller", "/hasel_controller_loop"}),
}


@pytest.mark.parametrize("launch_file", sorted(GRAPHS))
def test_every_node_answers_param_list_and_dump(launch_file, ros_domain, ros_env, tmp_path):
    import rclpy
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.executors import SingleThreadedExecutor

    yaml_name, overrides, expected = GRAPHS[launch_file]
    graph = GraphDescription.load(CONFIG / yaml_name,
                                  [f"recorder.output_dir={tmp_path / 'bags'}", *overrides])
    env = {**ros_env, **{str(k): str(v) for k, v in graph.env.items()}}
    procs = [RosProcess(n.argv(graph.base_dir, graph.use_sim_time, priorities=False), env,
                        name=n.name) for n in graph.nodes]
    try:
        for n, p in zip(graph.nodes, procs, strict=True):
            p.wait_for_line(rf"{n.exe} READY", timeout=90)
        with ros_context(ros_domain) as ctx:
            probe = rclpy.create_node("param_probe", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(probe)

            def found():
                return {(ns.rstrip("/") + "/" + name) for name, ns in
                        probe.get_node_names_and_namespaces()} - {"/param_probe"}
            spin_until(ex, lambda: expected <= found(), 30, f"the nodes {sorted(expected)}")
            nodes = sorted(found())
            lists = {n: probe.create_client(ListParameters, f"{n}/list_parameters")
                     for n in nodes}
            gets = {n: probe.create_client(GetParameters, f"{n}/get_parameters")
                    for n in nodes}
            # ros2cli's wait, for all nodes at once
            t_end = time.monotonic() + ROS2CLI_WAIT_S
            while time.monotonic() < t_end and not all(c.service_is_ready()
                                                       for c in lists.values()):
                ex.spin_once(timeout_sec=0.05)
            answered, without, hanging = {}, [], []
            for n in nodes:
                if not lists[n].service_is_ready():
                    # ros2cli: "Wait for service timed out", goes on: not blocking, provided
                    # the node has no parameter services at all (else they were just slow)
                    services = {s for s, _ in probe.get_service_names_and_types_by_node(
                        n.rsplit("/", 1)[1], n.rsplit("/", 1)[0] or "/")}
                    assert not any(s.endswith("_parameters") for s in services), (n, services)
                    without.append(n)
                    continue
                fut = lists[n].call_async(ListParameters.Request())
                try:
                    spin_until(ex, fut.done, CALL_TIMEOUT_S, f"{n} list_parameters")
                except AssertionError:
                    hanging.append(f"{n}: list_parameters")
                    continue
                names = list(fut.result().result.names)
                assert gets[n].wait_for_service(timeout_sec=ROS2CLI_WAIT_S), n
                fut = gets[n].call_async(GetParameters.Request(names=names))
                try:
                    spin_until(ex, fut.done, CALL_TIMEOUT_S, f"{n} get_parameters")
                except AssertionError:
                    hanging.append(f"{n}: get_parameters")
                    continue
                assert len(fut.result().values) == len(names), n
                answered[n] = names
            assert not hanging, f"these would hang ros2 param list/dump for ever: {hanging}"
            # every main node answers with its parameters; use_sim_time is everywhere
            mains = {n for n in expected if not n.endswith(("_reader", "_loop"))}
            assert mains <= set(answered), (sorted(answered), without)
            for n in answered:
                assert "use_sim_time" in answered[n], n
            # the recorder's batched reader, which no executor spins, has no services
            assert "/hasel_recorder_reader" in without, (sorted(answered), without)
    finally:
        for p in procs:
            p.stop(timeout=5.0)
