"""hasel_sim node in-process: every parameter has a value, publish_clock reads back the
value in effect (use_sim_time included), the output-stage base refuses bad or armed
reconfiguration, and the services arm, latch and reset as on the driver."""
from __future__ import annotations

import pytest
from ros_helpers import ros_context

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from hasel_sim.nodes.sim_node import SimNode  # noqa: E402

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

FAST = [Parameter("sensor_rate_hz", value=200.0), Parameter("integrator", value="dg")]


@pytest.mark.parametrize("overrides, clock", [
    ([], False),
    ([Parameter("use_sim_time", value=True)], True),      # the sim owns /clock
    ([Parameter("real_time_factor", value=2.0)], True),
    ([Parameter("publish_clock", value=True)], True),
])
def test_every_parameter_has_a_value_and_publish_clock_reads_back(ros_domain, overrides, clock):
    with ros_context(ros_domain) as ctx:
        node = SimNode(context=ctx, parameter_overrides=FAST + overrides)
        try:
            names = node.list_parameters([], 0).names
            values = node.get_parameters(names)
            unset = [p.name for p in values if p.type_ == Parameter.Type.NOT_SET]
            assert not unset, unset
            assert node.get_parameter("extensions").value == []
            assert node.get_parameter("publish_clock").value is clock
            assert (node.pub_clock is not None) is clock
            refused = node.set_parameters([Parameter("publish_clock", value=not clock)])[0]
            assert not refused.successful and "fixed at start" in refused.reason
        finally:
            node.destroy_node()


def test_guard_reconfiguration_and_services_on_the_sim(ros_domain):
    with ros_context(ros_domain) as ctx:
        # paced (2 x real time): the guard runs on sim time, so ticks are its clock
        node = SimNode(context=ctx, parameter_overrides=FAST + [
            Parameter("start_armed", value=False), Parameter("real_time_factor", value=2.0)])
        try:
            assert not node.guard.armed
            bad = node.set_parameters([Parameter("voltage_limit_v", value=12_000.0)])[0]
            assert not bad.successful and "amplifier" in bad.reason
            ok = node.set_parameters([Parameter("voltage_limit_v", value=5_000.0)])[0]
            assert ok.successful and node.guard.config.voltage_limit_v == 5000.0
            assert node._on_arm(None, Trigger.Response()).success and node.guard.armed
            armed = node.set_parameters([Parameter("slew_limit_v_per_s", value=1e4)])[0]
            assert not armed.successful and "disarm" in armed.reason
            assert node._on_estop(None, Trigger.Response()).success
            assert node.guard.estop_latched and not node.guard.armed
            assert not node._on_arm(None, Trigger.Response()).success   # latched
            assert node._on_reset(None, Trigger.Response()).success
            assert node._on_arm(None, Trigger.Response()).success
            # armed, but no command yet: the watchdog waits for the first one (issue 19)
            for _ in range(200):     # 1 s of sim ticks at 200 Hz, past the 0.5 s timeout
                node.tick()
            assert node.guard.armed and not node.guard.faulted
            assert node.submit_command(1000.0, node.guard_now()).accepted
            for _ in range(120):     # 0.6 s of sim time without another command
                node.tick()
            assert node.guard.faulted and "watchdog" in node.guard.status().fault_reason
            assert node.status_published > 0
        finally:
            node.destroy_node()
