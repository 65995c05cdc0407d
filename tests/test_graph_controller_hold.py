"""The controller node rides through a stall of its estimates (issue 27, docs/control.md
"Safety contract"): running at the 8 kV equilibrium, the estimates stop; the node
commands the law's last voltage again ("hold"), then ramps towards 0 V at
``stale_ramp_v_per_s`` ("ramp_down"), then 0 V ("stale"), each counted once in the
status; estimates that return during a hold bring it back to "running"."""
from __future__ import annotations

import threading
import time

import pytest
from graph_helpers import equilibrium_estimate
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env, spin_until

pytestmark = pytest.mark.graph   # starts ROS processes / an rclpy context (conftest.py, tiers)

RAMP_V_PER_S = 40_000.0   # test-sized: 8 kV in 0.2 s
HOLD_S = 0.3



def test_controller_holds_then_ramps_then_stale_and_counts_each():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from hasel_interfaces.msg import ControllerStatus, StateEstimate, VoltageCommand
    from hasel_interfaces.srv import SetTipPosition
    from hasel_ros import names, qos

    template = equilibrium_estimate()
    with DomainLease() as lease:
        proc = launch_executable(ros_env(lease.domain_id), "hasel_controller", [
            "--ros-args", "-p", "status_decimation:=1", "-p", f"stale_hold_s:={HOLD_S}",
            "-p", f"stale_ramp_v_per_s:={RAMP_V_PER_S}"])
        try:
            proc.wait_for_line("hasel_controller READY", timeout=60)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("hold_probe", context=ctx)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                lock = threading.Lock()
                log = []    # (kind, msg) in arrival order

                def keep(kind):
                    def cb(msg):
                        with lock:
                            log.append((kind, msg))
                    return cb
                node.create_subscription(ControllerStatus, names.absolute(
                    names.CONTROLLER_STATUS), keep("status"), qos.CONTROLLER_STATUS.sub)
                node.create_subscription(VoltageCommand, names.absolute(names.VOLTAGE_COMMAND),
                                         keep("cmd"), qos.CONTROLLER_STATUS.sub)
                est_pub = node.create_publisher(StateEstimate, names.absolute(
                    names.STATE_ESTIMATE), qos.STATE_ESTIMATE.pub)
                cli = node.create_client(SetTipPosition, names.absolute(names.SET_TIP_POSITION))
                assert cli.wait_for_service(timeout_sec=30)
                fut = cli.call_async(SetTipPosition.Request(tip_m=float(template.tip_m)))
                spin_until(ex, fut.done, 30, "setpoint answered")
                assert fut.result().success, fut.result().message

                def feed(seconds):
                    t_end = time.monotonic() + seconds
                    while time.monotonic() < t_end:
                        template.header.stamp = node.get_clock().now().to_msg()
                        template.measurement_stamp = template.header.stamp
                        est_pub.publish(template)
                        ex.spin_once(timeout_sec=0.002)

                def modes():
                    with lock:
                        return [m.mode for k, m in log if k == "status"]
                feed(1.0)
                spin_until(ex, lambda: "running" in modes(), 10, "running")
                feed(0.3)
                # a short stall (well within the hold), then estimates again
                with lock:
                    log.clear()
                t0 = time.monotonic()
                while time.monotonic() - t0 < HOLD_S / 3:
                    ex.spin_once(timeout_sec=0.01)
                feed(0.3)
                short = modes()
                assert "hold" in short and short[-1] == "running", short
                assert "ramp_down" not in short and "stale" not in short, short
                # a long stall: hold, ramp_down, stale (the log keeps the running before)
                t0 = time.monotonic()
                while time.monotonic() - t0 < HOLD_S + 8000.0 / RAMP_V_PER_S + 1.0:
                    ex.spin_once(timeout_sec=0.01)
                with lock:
                    got = list(log)
        finally:
            rc = proc.stop()
        assert rc == 0, proc.output()[-2000:]
    statuses = [m for k, m in got if k == "status"]
    seq = [s.mode for s in statuses]
    changes = [m for i, m in enumerate(seq) if i == 0 or seq[i - 1] != m]
    assert changes[-4:] == ["running", "hold", "ramp_down", "stale"], changes
    i_hold = len(seq) - 1 - seq[::-1].index("running") + 1   # the long stall's hold
    last_run = next(s for s in reversed(statuses[:i_hold]) if s.mode == "running")
    statuses = statuses[i_hold:]                               # the long stall only
    held = [s for s in statuses if s.mode == "hold"]
    assert all(s.voltage_v == last_run.voltage_v for s in held), "the law's last voltage"
    assert 1000.0 < last_run.voltage_v < 10_000.0
    ramp = [s.voltage_v for s in statuses if s.mode == "ramp_down"]
    assert ramp and all(0.0 < b <= a < last_run.voltage_v for a, b in zip(ramp, ramp[1:],
                                                                         strict=False))
    assert all(s.voltage_v == 0.0 for s in statuses if s.mode == "stale")
    # one more episode of each, counted in the status
    end = statuses[-1]
    assert end.hold_episodes == last_run.hold_episodes + 1
    assert end.ramp_down_episodes == last_run.ramp_down_episodes + 1 == 1
    assert end.stale_episodes == last_run.stale_episodes + 1
    # the commands are those of the statuses (no 0 V step between hold and ramp)
    cmds = [m for k, m in got if k == "cmd"]
    i_cmd = max(i for i, m in enumerate(cmds) if m.header.stamp == last_run.header.stamp)
    volts = [m.voltage_v for m in cmds[i_cmd:]]
    i_first_zero = next(i for i, v in enumerate(volts) if v == 0.0)
    assert all(v > 0.0 for v in volts[:i_first_zero]) and i_first_zero > 10
