"""Two complete rigs in two namespaces on one ROS domain do not cross (issue 19).

Each rig is a sim, the truth stand-in and the controller, every process started
with ``-r __ns:=/rigN`` as ``ros2 run``/launch would. The rigs get different
setpoints; each must reach its own, every topic and service exists once per
namespace, and nothing is published under the bare ``/hasel/...`` names.
"""
from __future__ import annotations

import time

import pytest
from graph_helpers import call_service
from ros_helpers import ros_context

from hasel_ros import names

#: test-sized rates in real time (two rigs on two shared cores)
SIM_ARGS = ["-p", "sensor_rate_hz:=200.0", "-p", "start_armed:=true"]
CTL_ARGS = ["-p", "rate_hz:=100.0", "-p", "K_b_tilde:=100.0", "-p", "K_Q_tilde:=1000.0"]
SETPOINTS_M = {"/rig1": 0.02, "/rig2": 0.012}


def _start_rig(launch, ns):
    ros = ["--ros-args", "-r", f"__ns:={ns}"]
    procs = [launch(exe="hasel_sim", args=[*ros, *SIM_ARGS], name=f"sim{ns}"),
             launch(exe="truth_estimator", args=ros, name=f"truth{ns}"),
             launch(exe="hasel_controller", args=[*ros, *CTL_ARGS], name=f"controller{ns}")]
    for p, line in zip(procs, ("hasel_sim READY", "truth_estimator READY", "hasel_controller READY"),
                       strict=True):
        p.wait_for_line(line, timeout=120)
    return procs


def test_two_rigs_in_two_namespaces_do_not_cross(launch, ros_domain):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from hasel_interfaces.msg import StateEstimate
    from hasel_interfaces.srv import SetTipPosition

    for ns in SETPOINTS_M:
        _start_rig(launch, ns)
    with ros_context(ros_domain) as ctx:
        node = rclpy.create_node("ns_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        tips = {ns: [] for ns in SETPOINTS_M}
        for ns in SETPOINTS_M:
            node.create_subscription(StateEstimate, names.absolute(names.GROUND_TRUTH, ns),
                                     lambda m, ns=ns: tips[ns].append(m.tip_m), QoSProfile(depth=50))
        for ns, tip in SETPOINTS_M.items():
            req = SetTipPosition.Request()
            req.tip_m = tip
            resp = call_service(node, ex, SetTipPosition, names.absolute(names.SET_TIP_POSITION, ns), req)
            assert resp.success, resp.message
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if all(len(v) > 50 and abs(v[-1] - SETPOINTS_M[ns]) < 4e-4 for ns, v in tips.items()):
                break
        for ns, v in tips.items():
            assert v, f"no ground truth from {ns}"
            assert abs(v[-1] - SETPOINTS_M[ns]) < 4e-4, f"{ns}: tip {v[-1]} m, setpoint {SETPOINTS_M[ns]} m"
        # each rig's topics exist in its namespace, with one publisher of each; none bare
        for topic in (names.MEASUREMENT, names.VOLTAGE_COMMAND, names.STATE_ESTIMATE, names.OUTPUT_STATUS):
            for ns in SETPOINTS_M:
                assert node.count_publishers(names.absolute(topic, ns)) == 1, (ns, topic)
            assert node.count_publishers(names.absolute(topic)) == 0, topic
        got = set(node.get_node_names_and_namespaces())
        for ns in SETPOINTS_M:
            assert {("hasel_sim", ns), ("truth_estimator", ns), ("hasel_controller", ns)} <= got, got
        node.destroy_node()


@pytest.mark.parametrize("ns", ["/rig3"])
def test_services_live_in_the_namespace(launch, ros_domain, ns):
    import rclpy

    ros = ["--ros-args", "-r", f"__ns:={ns}"]
    launch(exe="hasel_controller", args=[*ros, *CTL_ARGS], name="controller").wait_for_line(
        "hasel_controller READY", timeout=120)
    with ros_context(ros_domain) as ctx:
        node = rclpy.create_node("svc_probe", context=ctx)
        deadline = time.monotonic() + 20
        want = names.absolute(names.SET_TIP_POSITION, ns)
        while time.monotonic() < deadline and want not in dict(node.get_service_names_and_types()):
            time.sleep(0.1)
        services = dict(node.get_service_names_and_types())
        assert want in services
        assert names.absolute(names.SET_TIP_POSITION) not in services
        # the setpoint service is on the controller's own node
        on_node = dict(node.get_service_names_and_types_by_node("hasel_controller", ns))
        assert want in on_node, on_node
        node.destroy_node()
