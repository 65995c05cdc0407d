"""The controller as a ROS user meets it (issue 19): renamed and namespaced it stays one
named node (plus its ``<name>_loop`` companion) with the setpoint service on it; it reports
the output's state, commands 0 V while the output is down and runs again only once the
output is armed; SIGINT ends it with a 0 V command, a "stopped" status, exit code 0 and no
traceback. And every node of graph-a's serves its parameters with values (param dump)."""
from __future__ import annotations

import math
import time

import pytest
from graph_helpers import equilibrium_estimate
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env, spin_until

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

NS = "/rig2"



def test_controller_names_output_supervision_and_clean_exit():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from hasel_interfaces.msg import ControllerStatus, OutputStatus, StateEstimate, VoltageCommand
    from hasel_interfaces.srv import SetTipPosition
    from hasel_ros import qos

    template = equilibrium_estimate()
    with DomainLease() as lease:
        proc = launch_executable(ros_env(lease.domain_id), "hasel_controller", [
            "--ros-args", "-r", "__node:=ctl2", "-r", f"__ns:={NS}",
            "-p", "status_decimation:=5"])
        try:
            proc.wait_for_line("hasel_controller READY", timeout=60)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("probe", context=ctx)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                status, cmds = [], []
                node.create_subscription(ControllerStatus, f"{NS}/hasel/controller/status",
                                         status.append, 1000)
                node.create_subscription(VoltageCommand, f"{NS}/hasel/voltage_command",
                                         cmds.append, 1000)
                outside = []    # the default namespace's topic: the namespace isolates
                node.create_subscription(VoltageCommand, "/hasel/voltage_command",
                                         outside.append, 1000)
                est_pub = node.create_publisher(StateEstimate, f"{NS}/hasel/state_estimate", 100)
                out_pub = node.create_publisher(OutputStatus, f"{NS}/hasel/output/status",
                                                qos.OUTPUT_STATUS.pub)

                # --- one named node and its companion; the service on the named one
                def graph_ok():
                    nodes = node.get_node_names_and_namespaces()
                    return ("ctl2", NS) in nodes and ("ctl2_loop", NS) in nodes
                spin_until(ex, graph_ok, 30, "ctl2 and ctl2_loop in /rig2")
                nodes = node.get_node_names_and_namespaces()
                assert [n for n in nodes if n[0] == "ctl2"] == [("ctl2", NS)], nodes
                service = f"{NS}/hasel/controller/set_tip_position"
                spin_until(ex, lambda: service in dict(
                    node.get_service_names_and_types_by_node("ctl2", NS)), 30, "service on ctl2")
                cli = node.create_client(SetTipPosition, service)
                assert cli.wait_for_service(timeout_sec=30)
                fut = cli.call_async(SetTipPosition.Request(tip_m=0.02))
                spin_until(ex, fut.done, 30, "setpoint answered")
                assert fut.result().success, fut.result().message

                def drive(output, seconds, want_mode):
                    """Publish the output state and 200 Hz estimates; True once want_mode."""
                    if output is not None:
                        out_pub.publish(OutputStatus(armed=output[0], fault=output[1],
                                                     fault_reason="watchdog" if output[1] else ""))
                    t_end = time.monotonic() + seconds
                    while time.monotonic() < t_end:
                        template.header.stamp = node.get_clock().now().to_msg()
                        template.measurement_stamp = template.header.stamp
                        est_pub.publish(template)
                        ex.spin_once(timeout_sec=0.005)
                        if status and status[-1].mode == want_mode:
                            return True
                    return False

                spin_until(ex, lambda: est_pub.get_subscription_count() >= 1
                           and out_pub.get_subscription_count() >= 1, 30, "controller matched")
                assert drive(None, 20, "running"), [s.mode for s in status[-5:]]
                assert status[-1].output_state == "unknown"
                assert drive((True, False), 10, "running") and _settle(drive, status, "armed")

                # --- the output faults: output_down, 0 V, and it stays so after a reset alone
                assert drive((False, True), 10, "output_down"), [s.mode for s in status[-5:]]
                assert status[-1].output_state == "faulted" and "watchdog" in status[-1].reason
                n_before = len(cmds)
                drive((False, False), 1.0, "never")
                assert status[-1].mode == "output_down" and status[-1].output_state == "disarmed"
                assert len(cmds) > n_before and all(c.voltage_v == 0.0 for c in cmds[n_before:])
                assert status[-1].integral_state == [] or all(
                    v == 0.0 for v in status[-1].integral_state)
                # --- armed again (an explicit call on the output): running
                assert drive((True, False), 10, "running")
                assert outside == [] and len(cmds) > 100
                node.destroy_node()
            rc = proc.stop()
            out = proc.output()
            assert rc == 0, out
            assert "Traceback" not in out and "FATAL" not in out, out
            assert "0 V on exit" in out
        finally:
            proc.stop()


def _settle(drive, status, state):
    """Drive a little longer until the reported output state is ``state``."""
    for _ in range(20):
        if status and status[-1].output_state == state:
            return True
        drive(None, 0.1, "never")
    return False


@pytest.mark.parametrize("exe, name, args", [
    ("hasel_controller", "hasel_controller", []),
    ("hasel_estimator", "hasel_estimator", ["-p", "prediction:=exponential_euler"]),
    ("hasel_recorder", "hasel_recorder", ["-p", "output_dir:={tmp}"]),
    ("truth_estimator", "truth_estimator", []),
    # disarmed: an armed output refuses changes of its limits (the safety rule)
    ("hasel_sim", "hasel_sim", ["-p", "sensor_rate_hz:=200.0", "-p", "start_armed:=false"]),
])
def test_every_parameter_has_a_value_and_ints_pass_for_doubles(exe, name, args, tmp_path):
    """Issue 19: `ros2 param dump` needs a value for every declared parameter, and
    `ros2 param set ... 12000` (an integer) must be taken for a double."""
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
    from rclpy.executors import SingleThreadedExecutor

    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    with DomainLease() as lease:
        proc = launch_executable(ros_env(lease.domain_id), exe, ["--ros-args", *args])
        try:
            proc.wait_for_line(f"{name} READY", timeout=120)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("param_probe", context=ctx)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)

                def call(srv, suffix, req):
                    cli = node.create_client(srv, f"/{name}/{suffix}")
                    assert cli.wait_for_service(timeout_sec=30), suffix
                    fut = cli.call_async(req)
                    spin_until(ex, fut.done, 30, suffix)
                    return fut.result()
                names = call(ListParameters, "list_parameters", ListParameters.Request()).result.names
                assert "use_sim_time" in names and len(names) > 1
                values = call(GetParameters, "get_parameters",
                              GetParameters.Request(names=names)).values
                assert len(values) == len(names)
                unset = [n for n, v in zip(names, values, strict=True)
                         if v.type == ParameterType.PARAMETER_NOT_SET]
                assert unset == [], unset
                desc = call(DescribeParameters, "describe_parameters",
                            DescribeParameters.Request(names=names)).descriptors
                assert [d.name for d in desc] == list(names)
                doubles = [d.name for d in desc if d.type == ParameterType.PARAMETER_DOUBLE
                           and not d.read_only and d.name != "use_sim_time"]
                by_value = {d: values[list(names).index(d)].double_value for d in doubles}
                for pname in sorted(by_value, key=by_value.get)[-1:]:   # the largest
                    value = values[list(names).index(pname)].double_value
                    as_int = ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                            integer_value=int(round(value)) or 1)
                    res = call(SetParameters, "set_parameters", SetParameters.Request(
                        parameters=[Parameter(name=pname, value=as_int)])).results[0]
                    assert res.successful, (pname, res.reason)
                    got = call(GetParameters, "get_parameters",
                               GetParameters.Request(names=[pname])).values[0]
                    assert got.type == ParameterType.PARAMETER_DOUBLE
                    assert math.isclose(got.double_value, as_int.integer_value)
                node.destroy_node()
            assert proc.stop() == 0, proc.output()
        finally:
            proc.stop()
