"""Every node's parameters can be listed, described and read, as ``ros2 param
dump`` does; a double parameter accepts an integer (issue 19)."""
from __future__ import annotations

import time

import pytest
from ros_helpers import ros_context

NODES = [  # (executable, node name, READY line, extra args)
    ("hasel_sim", "hasel_sim", "hasel_sim READY", ["-p", "sensor_rate_hz:=200.0"]),
    ("truth_estimator", "truth_estimator", "truth_estimator READY", []),
    ("hasel_controller", "hasel_controller", "hasel_controller READY", []),
    ("hasel_estimator", "hasel_estimator", "hasel_estimator READY", []),
    ("hasel_recorder", "hasel_recorder", "hasel_recorder READY", []),
]


def _call(node, ex, srv, name, req, timeout=30.0):
    cli = node.create_client(srv, name)
    assert cli.wait_for_service(timeout_sec=timeout), f"{name} not available"
    fut = cli.call_async(req)
    deadline = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    assert fut.done(), f"{name}: no answer"
    node.destroy_client(cli)
    return fut.result()


@pytest.mark.parametrize("exe, name, ready, extra", NODES, ids=[n[0] for n in NODES])
def test_parameters_list_describe_get(launch, ros_domain, tmp_path, exe, name, ready, extra):
    import rclpy
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
    from rclpy.executors import SingleThreadedExecutor

    args = ["--ros-args", *extra]
    if exe == "hasel_recorder":
        args += ["-p", f"output_dir:={tmp_path}"]
    launch(exe=exe, args=args, name=exe).wait_for_line(ready, timeout=120)
    with ros_context(ros_domain) as ctx:
        node = rclpy.create_node("param_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        listed = _call(node, ex, ListParameters, f"/{name}/list_parameters",
                       ListParameters.Request()).result.names
        assert len(listed) > 1, listed
        req = DescribeParameters.Request()
        req.names = list(listed)
        desc = _call(node, ex, DescribeParameters, f"/{name}/describe_parameters", req).descriptors
        assert [d.name for d in desc] == list(listed)
        req = GetParameters.Request()
        req.names = list(listed)
        values = _call(node, ex, GetParameters, f"/{name}/get_parameters", req).values
        # ros2 param dump returns nothing at all when one value is NOT_SET
        unset = [n for n, v in zip(listed, values, strict=True) if v.type == ParameterType.PARAMETER_NOT_SET]
        assert len(values) == len(listed) and not unset, f"parameters without a value: {unset}"
        node.destroy_node()


def test_a_double_parameter_accepts_an_integer(launch, ros_domain):
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.executors import SingleThreadedExecutor

    launch(exe="hasel_controller", args=["--ros-args"], name="ctl").wait_for_line(
        "hasel_controller READY", timeout=120)
    with ros_context(ros_domain) as ctx:
        node = rclpy.create_node("int_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        req = SetParameters.Request()
        req.parameters = [Parameter(name="K_b_tilde", value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=12000))]
        res = _call(node, ex, SetParameters, "/hasel_controller/set_parameters", req).results[0]
        assert res.successful, res.reason
        req = GetParameters.Request()
        req.names = ["K_b_tilde"]
        v = _call(node, ex, GetParameters, "/hasel_controller/get_parameters", req).values[0]
        assert v.type == ParameterType.PARAMETER_DOUBLE and v.double_value == 12000.0
        # and an invalid one is still refused by the gains' validation
        req = SetParameters.Request()
        req.parameters = [Parameter(name="K_b_tilde", value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=-5))]
        res = _call(node, ex, SetParameters, "/hasel_controller/set_parameters", req).results[0]
        assert not res.successful
        node.destroy_node()
