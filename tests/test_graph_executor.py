"""The graph's executor choice (HASEL_EXECUTOR, hasel_ros.spin) and the
truth stand-in's raw relay.

* Under each executor a node process relays real messages, serves its
  parameter services (on-set callback refusing a read-only parameter), and
  exits 0 with its final report on SIGINT and on SIGTERM (the
  EventsExecutor's own ``spin()`` does not return on either; the helper's
  ``spin_once`` loop must).
* A bad HASEL_EXECUTOR is refused at start (exit 1, the reason printed).
* The relay's CDR rewrite gives exactly the message with the new status.
"""
from __future__ import annotations

import os
import signal
import time

import pytest
from ros_helpers import ros_context, spin_until

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)


def _truth_msg(status="ground_truth"):
    from hasel_interfaces.msg import StateEstimate
    m = StateEstimate()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345_000_000
    m.header.frame_id = "hasel_rig"
    m.measurement_stamp = m.header.stamp
    m.n = 3
    m.theta_rad, m.l_p_m, m.p_nms = [0.1, -0.2, 0.3], [1e-3, 2e-3, 3e-3], [1e-7, 0.0, -1e-7]
    m.phi_wb, m.q_c = [1e-9, 2e-9, 3e-9], [1e-8, 2e-8, 3e-8]
    m.tip_m, m.voltage_v = 0.0201, 5123.0
    m.std_dev = [0.0] * 15
    m.status = status
    return m


def test_relabel_rewrites_only_the_status():
    from rclpy.serialization import deserialize_message, serialize_message

    from hasel_interfaces.msg import StateEstimate
    from hasel_sim.nodes.truth_estimator import relabel

    msg = _truth_msg()
    raw = serialize_message(msg)
    expected = _truth_msg("truth_stand_in")
    for pad in range(4):      # from the wire, the payload is padded to a multiple of 4
        out = relabel(raw + b"\0" * pad)
        assert out is not None
        assert deserialize_message(out, StateEstimate) == expected
    # a layout it does not know: the caller deserialises instead
    assert relabel(serialize_message(_truth_msg("ok"))) is None
    assert relabel(b"\x01\x01\x00\x00" + serialize_message(msg)[4:]) is None


def test_executor_kind_is_validated(monkeypatch):
    from hasel_ros.spin import EXECUTOR_ENV, executor_kind

    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_kind() == "events"
    monkeypatch.setenv(EXECUTOR_ENV, "Single")
    assert executor_kind() == "single"
    assert executor_kind("events") == "events"
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    with pytest.raises(ValueError, match="HASEL_EXECUTOR"):
        executor_kind()


def test_bad_executor_is_refused_at_start(launch):
    proc = launch(exe="truth_estimator", env_extra={"HASEL_EXECUTOR": "fastest"})
    deadline = time.monotonic() + 30
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() == 1, proc.output()
    assert "HASEL_EXECUTOR must be one of events, single" in proc.output()


@pytest.mark.parametrize("kind", ["events", "single"])
def test_node_relays_serves_parameters_and_stops_cleanly(kind, ros_domain, launch):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hasel_interfaces.msg import StateEstimate

    for sig in (signal.SIGINT, signal.SIGTERM):
        # the controller: subscription, timer, setpoint service thread, parameters
        ctl = launch(exe="hasel_controller", env_extra={"HASEL_EXECUTOR": kind},
                     name=f"ctl_{kind}_{sig.name}")
        truth = launch(exe="truth_estimator", env_extra={"HASEL_EXECUTOR": kind},
                       name=f"truth_{kind}_{sig.name}")
        ctl.wait_for_line("hasel_controller READY", timeout=60)
        truth.wait_for_line("truth_estimator READY", timeout=60)
        assert f"executor: {kind}" in ctl.output()
        with ros_context(ros_domain) as ctx:
            import rclpy
            node = rclpy.create_node("probe", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            q = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
            got = []
            pub = node.create_publisher(StateEstimate, "/hasel/sim/ground_truth", q)
            node.create_subscription(StateEstimate, "/hasel/state_estimate", got.append, q)
            spin_until(ex, lambda: pub.get_subscription_count() >= 1
                       and node.count_publishers("/hasel/state_estimate") >= 1, 30,
                       "the relay matched")
            time.sleep(0.3)
            for _ in range(20):
                pub.publish(_truth_msg())
                ex.spin_once(timeout_sec=0.01)
            spin_until(ex, lambda: len(got) >= 20, 30, "20 relayed estimates")
            assert {m.status for m in got} == {"truth_stand_in"}
            assert got[0].theta_rad.tolist() == [0.1, -0.2, 0.3]

            # parameter service of the controller: a read-only one is refused,
            # a gain is validated by the on-set callback
            cli = node.create_client(SetParameters, "/hasel_controller/set_parameters")
            assert cli.wait_for_service(timeout_sec=30)

            def set_param(name, value):
                req = SetParameters.Request()
                req.parameters = [Parameter(name=name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=value))]
                fut = cli.call_async(req)
                spin_until(ex, fut.done, 30, f"set {name}")
                return fut.result().results[0]
            assert not set_param("rate_hz", 100.0).successful
            assert not set_param("K_b_tilde", -1.0).successful
            assert set_param("K_b_tilde", 2e4).successful
            node.destroy_node()
        for proc, report in ((ctl, "hasel_controller: published"),
                             (truth, "truth_estimator: republished 20 estimates (0 deserialised)")):
            os.killpg(proc.pid, sig)
            deadline = time.monotonic() + 20
            while proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            assert proc.poll() == 0, f"{proc.name}: exit {proc.poll()}\n{proc.output()}"
            assert report in proc.output(), proc.output()
