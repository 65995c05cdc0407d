"""hasel_interfaces between two real processes on loopback, per-test domain.

Process A (a subprocess) publishes StateEstimate (n=4, every array filled)
on /hasel/state_estimate and serves SetTipPosition on
/hasel/controller/set_tip_position. This test process is B: it receives the
message, checks every field and calls the service twice (accepted, refused).
"""
import math
import textwrap

import pytest
from ros_helpers import ros_context, spin_until

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

N = 4

SERVER = textwrap.dedent(
    """
    import math, sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from hasel_interfaces.msg import StateEstimate
    from hasel_interfaces.srv import SetTipPosition

    N = 4
    rclpy.init()
    node = rclpy.create_node("roundtrip_server")
    pub = node.create_publisher(StateEstimate, "/hasel/state_estimate", 10)
    seq = [0]

    def tick():
        m = StateEstimate()
        now = node.get_clock().now().to_msg()
        m.header.stamp = now
        m.header.frame_id = "hasel"
        m.measurement_stamp = now
        m.n = N
        m.theta_rad = [0.1 * (i + 1) for i in range(N)]
        m.l_p_m = [0.01 + 0.001 * i for i in range(N)]
        m.p_nms = [-1e-6 * (i + 1) for i in range(N)]
        m.phi_wb = [2e-3 * (i + 1) for i in range(N)]
        m.q_c = [1e-7 * (i + 1) for i in range(N)]
        m.tip_m = 0.0123
        m.voltage_v = 4321.0
        m.std_dev = [1e-3 * k for k in range(5 * N)]
        m.covariance = [float(k) for k in range((5 * N) ** 2)]
        m.tip_std_m = 1e-4
        m.diverged = False
        m.status = "ok #%d" % seq[0]
        seq[0] += 1
        pub.publish(m)

    def handle(req, resp):
        if math.isfinite(req.tip_m) and 0.0 <= req.tip_m <= 0.05:
            resp.success = True
            resp.message = "accepted %.4f m" % req.tip_m
            resp.equilibrium_voltage_v = 2.0e5 * req.tip_m
        else:
            resp.success = False
            resp.message = "refused: reachable range 0..0.05 m"
            resp.equilibrium_voltage_v = float("nan")
        return resp

    node.create_service(SetTipPosition, "/hasel/controller/set_tip_position", handle)
    node.create_timer(0.02, tick)
    print("READY", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print("STOPPED", flush=True)
    """
)


def test_state_estimate_and_setpoint_service_across_processes(ros_domain, launch):
    from rclpy.executors import SingleThreadedExecutor

    from hasel_interfaces.msg import StateEstimate
    from hasel_interfaces.srv import SetTipPosition

    server = launch(code=SERVER, name="roundtrip_server")
    server.wait_for_line("READY", timeout=30)

    with ros_context(ros_domain) as ctx:
        import rclpy

        node = rclpy.create_node("roundtrip_client", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        got = []
        node.create_subscription(StateEstimate, "/hasel/state_estimate", got.append, 10)
        spin_until(ex, lambda: len(got) >= 3, timeout=20, what="3 StateEstimate messages")

        m = got[-1]
        assert m.n == N
        assert list(m.theta_rad) == pytest.approx([0.1, 0.2, 0.3, 0.4])
        assert list(m.l_p_m) == pytest.approx([0.010, 0.011, 0.012, 0.013])
        assert list(m.p_nms) == pytest.approx([-1e-6, -2e-6, -3e-6, -4e-6])
        assert list(m.phi_wb) == pytest.approx([2e-3, 4e-3, 6e-3, 8e-3])
        assert list(m.q_c) == pytest.approx([1e-7, 2e-7, 3e-7, 4e-7])
        assert m.tip_m == pytest.approx(0.0123)
        assert m.voltage_v == 4321.0
        assert len(m.std_dev) == 5 * N and m.std_dev[7] == pytest.approx(7e-3)
        assert len(m.covariance) == (5 * N) ** 2 and m.covariance[-1] == (5 * N) ** 2 - 1
        assert m.tip_std_m == pytest.approx(1e-4)
        assert m.diverged is False
        assert m.status.startswith("ok #")
        assert m.header.frame_id == "hasel"
        assert m.header.stamp.sec > 0
        assert (m.measurement_stamp.sec, m.measurement_stamp.nanosec) == (
            m.header.stamp.sec, m.header.stamp.nanosec)
        # successive messages really are successive publications
        assert len({g.status for g in got}) == len(got)

        cli = node.create_client(SetTipPosition, "/hasel/controller/set_tip_position")
        assert cli.wait_for_service(timeout_sec=20), "service not discovered"

        def call(tip):
            fut = cli.call_async(SetTipPosition.Request(tip_m=tip))
            spin_until(ex, fut.done, timeout=10, what=f"SetTipPosition({tip}) response")
            return fut.result()

        ok = call(0.02)
        assert ok.success is True
        assert ok.message == "accepted 0.0200 m"
        assert ok.equilibrium_voltage_v == pytest.approx(4000.0)

        refused = call(float("nan"))
        assert refused.success is False
        assert "refused" in refused.message
        assert math.isnan(refused.equilibrium_voltage_v)

        ex.shutdown()
        node.destroy_node()

    assert server.poll() is None, f"server died:\n{server.output()}"
    rc = server.stop()
    assert rc == 0, f"server exit code {rc} on SIGINT:\n{server.output()}"
    assert "STOPPED" in server.output()


def test_domains_are_isolated(ros_domain, launch):
    """A publisher on another domain id must not be heard on ours."""
    from rclpy.executors import SingleThreadedExecutor
    from ros_helpers import DomainLease

    from hasel_interfaces.msg import StateEstimate

    with DomainLease() as other:
        assert other.domain_id != ros_domain
        server = launch(code=SERVER, name="other_domain_server",
                        env_extra={"ROS_DOMAIN_ID": other.domain_id})
        server.wait_for_line("READY", timeout=30)
        with ros_context(ros_domain) as ctx:
            import rclpy

            node = rclpy.create_node("isolation_probe", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            got = []
            node.create_subscription(StateEstimate, "/hasel/state_estimate", got.append, 10)
            with pytest.raises(AssertionError, match="timed out"):
                spin_until(ex, lambda: bool(got), timeout=1.5, what="a message")
            ex.shutdown()
            node.destroy_node()
        assert server.stop() == 0
